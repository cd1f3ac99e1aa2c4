"""The results table: columns with units, cells that read back as written, and a summary
whose numbers are the ones computed by hand from the rows."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import pytest

from markerservo.batch.plan import RunSpec, SweepSpec, parse_axes
from markerservo.batch.table import (
    columns,
    csv_text,
    deterministic,
    param_column,
    read_csv,
    row_of,
    summarise,
    wilson,
    write_results,
)

METRICS: dict[str, Any] = {
    "behavior": "chase", "success": True, "reason": "holding STOPPED at 11.3 s",
    "sim_time_s": 11.3, "state": "STOPPED", "true_final_distance_error_m": 0.0297,
    "true_final_heading_error_deg": -0.61, "collisions": 0, "camera_frames": 336,
    "real_time_factor": 1.5, "behaviour_success": True, "judge": "truly 3.0 cm",
    "sensing": {"profile": "realistic", "front": {"latency_s": 0.093, "jpeg_quality": 84},
                "tb3_odometry_scale": [1.0, 1.01, 0.96]},
    "min_clearance_m": None,
}  # fmt: skip


def test_param_columns_carry_units_as_the_timeseries_does() -> None:
    assert param_column("k_lin", "1/s") == "param_k_lin_per_s"
    assert param_column("d_desired", "m") == "param_d_desired_m"
    assert param_column("v_max", "m/s") == "param_v_max_mps"
    assert param_column("w_max", "rad/s") == "param_w_max_radps"
    assert param_column("target_id", "") == "param_target_id"
    assert param_column("search_look_s", "s") == "param_search_look_s"


def test_a_row_from_metrics_has_every_column_in_order() -> None:
    run = RunSpec(3, "chase", "chase", 7, {"k_lin": 0.5, "d_desired": 0.3})
    row = row_of(run, METRICS, wall_s=2.5)
    cols = columns([row])
    assert cols[:14] == [
        "index", "behaviour", "scene", "seed", "profile", "param_k_lin_per_s",
        "param_d_desired_m", "success", "behaviour_success", "state", "reason", "judge",
        "error", "true_final_distance_error_m",
    ]  # fmt: skip
    assert cols[-2:] == ["wall_time_s", "wall_real_time_factor"]
    assert row["profile"] == "realistic" and row["sensing_front_latency_s"] == 0.093
    assert row["sensing_tb3_odometry_scale_2"] == 0.96
    assert "behavior" not in row and "real_time_factor" not in row
    assert deterministic(row).keys() == set(row) - {"wall_time_s", "wall_real_time_factor"}


def test_cells_read_back_as_written() -> None:
    run = RunSpec(0, "chase", "chase", 0, {"k_lin": 0.1 + 0.2})
    row = row_of(run, METRICS, 1.0)
    back = next(csv.DictReader(io.StringIO(csv_text([row]))))
    assert float(back["param_k_lin_per_s"]) == 0.1 + 0.2  # repr: every digit
    assert back["success"] == "1" and back["min_clearance_m"] == "" and back["error"] == ""
    failed = row_of(run, {}, 1.0, error="SceneError: bad")
    back = next(csv.DictReader(io.StringIO(csv_text([failed]))))
    assert back["success"] == "0" and back["reason"] == back["error"] == "SceneError: bad"


def test_wilson_interval_matches_the_textbook_values() -> None:
    lo, hi = wilson(8, 10)  # Wilson (1927); e.g. Newcombe (1998) table I: 0.490-0.943
    assert (round(lo, 3), round(hi, 3)) == (0.490, 0.943)
    assert wilson(0, 4)[0] == 0.0 and wilson(4, 4)[1] == 1.0
    assert all(math.isnan(v) for v in wilson(0, 0))


def _rows(spec: SweepSpec) -> list[dict[str, Any]]:
    """Five runs: k_lin 0.5 (3 runs, 2 succeed), k_lin 1.0 (2 runs, 1 succeeds)."""
    data = [(0.5, True, 0.01, -2.0), (0.5, True, -0.03, 1.0), (0.5, False, 0.20, 10.0),
            (1.0, True, 0.02, 0.5), (1.0, False, math.nan, math.nan)]  # fmt: skip
    rows = []
    for i, (k, ok, e_d, e_th) in enumerate(data):
        m = {"success": ok, "sim_time_s": 10.0 + i, "true_final_distance_error_m": e_d,
             "true_final_heading_error_deg": e_th}  # fmt: skip
        rows.append(row_of(RunSpec(i, "chase", "chase", i, {"k_lin": k}), m, 1.0 + i))
    return rows


def test_the_summary_equals_a_hand_computation_from_the_rows(tmp_path: Path) -> None:
    spec = SweepSpec("chase", ("chase",), tuple(range(5)), parse_axes("chase", ["k_lin=0.5,1.0"]))
    rows = _rows(spec)
    s = summarise(spec, rows, planned=5)
    assert s["complete"] and (s["runs"], s["successes"], s["success_rate"]) == (5, 3, 0.6)
    assert s["wilson_95"] == pytest.approx(list(wilson(3, 5)))
    # |e_d| of the four runs with a value: 0.01 0.02 0.03 0.20 -> median 0.025;
    # p90 (linear) = 0.03 + 0.7 * (0.20 - 0.03) = 0.149
    d = s["true_final_distance_error_m"]
    assert d["n"] == 4 and d["median"] == pytest.approx(0.025) and d["p90"] == pytest.approx(0.149)
    assert s["true_final_heading_error_deg"]["median"] == pytest.approx(1.5)
    assert s["sim_time_s"]["median"] == 12.0
    g05, g10 = s["by_param"]["k_lin"]
    assert (g05["value"], g05["runs"], g05["successes"]) == (0.5, 3, 2)
    assert g05["true_final_distance_error_m"]["median"] == pytest.approx(0.03)
    assert (g10["value"], g10["runs"], g10["successes"], g10["success_rate"]) == (1.0, 2, 1, 0.5)
    assert g10["true_final_distance_error_m"]["n"] == 1
    assert s["wall_run_time_s"]["total"] == 1.0 + 2.0 + 3.0 + 4.0 + 5.0
    # the files: rows by index whatever order they came in, and the spec beside them
    write_results(tmp_path, spec, rows[::-1], planned=6)
    back = read_csv(tmp_path / "runs.csv")
    assert [r["index"] for r in back] == ["0", "1", "2", "3", "4"]
    assert back[4]["true_final_distance_error_m"] == ""  # NaN: a missing value
    js = json.loads((tmp_path / "runs.json").read_text())
    assert js["complete"] is False and js["planned"] == 6 and js["finished"] == 5
    assert js["spec"]["params"] == {"k_lin": [0.5, 1.0]} and js["spec"]["seeds"] == "0:5"
    assert js["rows"][4]["true_final_distance_error_m"] is None
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["successes"] == 3 and summary["complete"] is False


def test_a_drawn_range_is_summarised_in_quantile_bins() -> None:
    spec = SweepSpec("chase", ("chase",), tuple(range(8)), parse_axes("chase", ["k_ang=0.5:2"]),
                     sample=8)  # fmt: skip
    rows = [row_of(RunSpec(i, "chase", "chase", i, {"k_ang": 0.5 + 0.2 * i}),
                   {"success": i % 2 == 0}, 1.0) for i in range(8)]  # fmt: skip
    bins = summarise(spec, rows, 8)["by_param"]["k_ang"]
    assert [b["runs"] for b in bins] == [2, 2, 2, 2] and [b["successes"] for b in bins] == [1] * 4
    assert bins[0]["label"] == "0.5-0.85" and bins[0]["value"] == pytest.approx(0.675)
