"""The closed loop the CLI and the demo run: sim -> perception -> behaviour -> limits -> report."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from markerservo.runner import RunConfig, run

FILES = {
    "video.mp4",
    "errors.png",
    "commands.png",
    "trajectory.png",
    "metrics.json",
    "events.jsonl",
}


def test_chase_run_reaches_the_goal_and_writes_the_run_directory(tmp_path: Path) -> None:
    result = run(RunConfig("chase", "chase", seed=1, duration=40.0, out_dir=tmp_path, video=True))
    m = result.metrics
    assert m["success"], m["reason"]
    assert {p.name for p in tmp_path.iterdir()} >= FILES
    assert abs(m["true_final_distance_error_m"]) < 0.05
    assert abs(m["true_final_heading_error_deg"]) < 10.0
    assert m["collisions"] == 0
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    assert on_disk["success"] is True and on_disk["behavior"] == "chase"
    states = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert any(e.get("to") == "STOPPED" for e in states)


def test_ctrl_c_stops_the_robot_and_still_writes_everything(tmp_path: Path) -> None:
    calls = {"n": 0}

    def interrupt_after_a_second(t: float, state: str) -> None:
        calls["n"] += 1
        if t > 1.0:
            raise KeyboardInterrupt

    result = run(
        RunConfig("chase", "chase", seed=0, duration=30.0, out_dir=tmp_path, video=True),
        progress=interrupt_after_a_second,
    )
    assert result.interrupted
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["interrupted"] is True and m["success"] is False
    assert {p.name for p in tmp_path.iterdir()} >= FILES
    assert 1.0 < m["sim_time_s"] < 2.0


def test_bad_duration_is_a_clear_error() -> None:
    from markerservo.errors import MarkerServoError

    with pytest.raises(MarkerServoError, match="duration"):
        run(RunConfig(duration=math.nan, out_dir=None))
