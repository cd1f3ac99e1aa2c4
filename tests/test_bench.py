"""``markerservo bench --quick`` over every suite once (into tmp_path): structure + invariants.

Runs the real suites (renderer, detectors, closed-loop simulator), small. No timing asserts
(the machine is shared): the speed ratio must be present; its value is the full run's.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from markerservo.bench import SUITES, get_suites
from markerservo.cli import main as cli_main
from markerservo.errors import MarkerServoError

REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real" / "apriltag"


def main(argv: list[str]) -> int:
    """The CLI as a function returning its exit code (typer exits through SystemExit)."""
    try:
        return cli_main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


IMPLEMENTED = [s for s in SUITES if s in ("detect", "pose", "intrinsics", "peers")]


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    out = tmp_path_factory.mktemp("bench")
    assert main(["bench", *IMPLEMENTED, "--quick", "--out", str(out)]) == 0
    return json.loads((out / "results.json").read_text()), out


def test_every_suite_wrote_its_key_and_plots(results: tuple[dict[str, Any], Path]) -> None:
    data, out = results
    assert data["machine"]["opencv"]
    assert data["machine"]["cpu_count"] >= 1
    for name in IMPLEMENTED:
        assert name in data, name
        run = data[name]["_run"]
        assert run["quick"] is True
        assert run["figures"], name
        for f in run["figures"]:
            p = out / f
            assert p.is_file() and p.stat().st_size > 5000, f
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_peers_match_visp_and_rvc3(results: tuple[dict[str, Any], Path]) -> None:
    peers = results[0]["peers"]
    v = peers["visp_ibvs_4pts"]
    assert abs(v["iterations_constant_gain"] - 191) <= 1
    assert v["iterations_adaptive_gain"] <= 91
    assert v["final_error"] < 1e-4
    r = peers["rvc3_ibvs"]
    assert set(r) >= {"steps_exact_depth", "steps_depth_1", "steps_depth_10"}
    assert abs(r["steps_exact_depth"] - 85) <= 2


def test_detect_ratio_and_real_photo_recall(results: tuple[dict[str, Any], Path]) -> None:
    d = results[0]["detect"]
    assert 0.0 < d["rendered_ratio_ours_opencv"] < 10.0  # present and sane; gate: full run
    if REAL.is_dir():
        ours = d["real_photos"]["ours"]
        assert ours["found"] == 48 and ours["known"] == 48
        assert ours["false_ids"] == 0 and ours["duplicates"] == 0
        assert d["real_photos"]["opencv"]["found"] < 48


def test_intrinsics_measured_beside_prediction(results: tuple[dict[str, Any], Path]) -> None:
    d = results[0]["intrinsics"]
    for r in d["focal"]:
        if r["which"] == "fx_fy":  # depth scales with f: measured within 3 points of e
            assert abs(r["measured_rel_error"] - r["predicted_rel_error"]) < 0.03
    for r in d["principal_point"]:
        assert r["measured_lateral_error_m"] == pytest.approx(
            r["predicted_lateral_error_m"], rel=0.1
        )


def test_pose_cells_cover_methods(results: tuple[dict[str, Any], Path]) -> None:
    cells = results[0]["pose"]["cells"]
    assert cells
    for c in cells:
        assert c["ippe"]["detection_rate"] > 0
        assert c["ippe"]["median_position_error_m"] < 0.05


def test_running_one_suite_keeps_the_others(results: tuple[dict[str, Any], Path]) -> None:
    _data, out = results
    assert main(["bench", "peers", "--quick", "--out", str(out)]) == 0
    again = json.loads((out / "results.json").read_text())
    assert set(IMPLEMENTED) <= set(again)


def test_unknown_suite_is_a_user_error() -> None:
    with pytest.raises(MarkerServoError, match="unknown bench suite"):
        get_suites(["nope"])
