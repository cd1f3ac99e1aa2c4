"""The same sweep on every backend gives the same table: each run is determined by its
seed and parameters, so only the wall-clock columns may differ (real simulator runs under
realistic sensing, a handful of short ones)."""

from __future__ import annotations

from typing import Any

import pytest

from markerservo.batch.backends import LocalBackend, RayBackend, run_ordered
from markerservo.batch.execute import execute, run_one
from markerservo.batch.plan import RunSpec, SweepSpec, all_runs, parse_axes
from markerservo.batch.table import deterministic


@pytest.fixture(scope="module")
def runs() -> list[RunSpec]:
    """4 runs of 6 s: two seeds x two gains, realistic sensing (each seed draws its own)."""
    spec = SweepSpec("chase", ("chase",), (0, 1), parse_axes("chase", ["k_lin=0.5,1.0"]),
                     duration=6.0, profile="realistic")  # fmt: skip
    return all_runs(spec)


@pytest.fixture(scope="module")
def in_process(runs: list[RunSpec]) -> list[dict[str, Any]]:
    out = execute(LocalBackend(1), runs)
    assert not out.interrupted and out.planned == len(runs)
    return out.rows


def _table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [deterministic(r) for r in rows]


def test_one_process_gives_a_row_per_run_from_the_seeded_sensing(
    in_process: list[dict[str, Any]],
) -> None:
    assert [r["index"] for r in in_process] == [0, 1, 2, 3]
    assert all(r["error"] == "" and r["profile"] == "realistic" for r in in_process)
    # the two seeds drew different sensing; the same seed drew the same for both gains
    lat = [r["sensing_front_latency_s"] for r in in_process]
    assert lat[0] != lat[1] and lat[0] == lat[2] and lat[1] == lat[3]
    assert all(r["wall_time_s"] > 0 for r in in_process)


def test_two_worker_processes_give_the_same_table(
    runs: list[RunSpec], in_process: list[dict[str, Any]]
) -> None:
    out = execute(LocalBackend(2), runs)
    assert not out.interrupted
    assert _table(out.rows) == _table(in_process)


def test_ray_on_a_local_instance_gives_the_same_table(
    runs: list[RunSpec], in_process: list[dict[str, Any]]
) -> None:
    pytest.importorskip("ray")
    rows = run_ordered(RayBackend(None, jobs=2), run_one, runs)
    assert _table(rows) == _table(in_process)


def test_a_run_that_raises_is_a_row_with_its_error_not_the_end_of_the_sweep() -> None:
    row = run_one(RunSpec(4, "chase", "no_such_scene", 0, {"k_lin": 0.5}))
    assert row["index"] == 4 and row["success"] is False and row["param_k_lin_per_s"] == 0.5
    assert row["error"].startswith("SceneError: ") and row["reason"] == row["error"]
