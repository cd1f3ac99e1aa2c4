"""The closed loop the CLI and the demo run: sim -> perception -> behaviour -> limits -> report."""

from __future__ import annotations

import json
import math
from dataclasses import replace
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


def test_record_writes_ros2_mcap_and_the_tracker_runs(tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "run.mcap"
    result = run(
        RunConfig("chase", "chase", seed=2, duration=2.0, out_dir=None, record=bag, tracker=True)
    )
    # 30 fps for 2 s, less the frames still in flight (realistic sensing: image latency)
    latency = result.metrics["sensing"]["front"]["latency_s"]
    frames = sum(k / 30 + latency <= 2.0 + 1e-9 for k in range(1, 61))
    assert 54 <= frames < 60
    assert result.metrics["camera_frames"] == frames
    assert result.metrics["seen_after_first_sight"] > 0.9  # the tracker passes markers on
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
    # JPEG at 10 Hz (the size budget of a Foxglove-ready file), each with its camera_info
    images = counts["/camera/image_raw/compressed"]
    assert images == counts["/camera/camera_info"] and 18 <= images <= 21
    assert types["/camera/image_raw/compressed"] == "sensor_msgs/msg/CompressedImage"
    assert types["/cmd_vel"] == "geometry_msgs/msg/Twist"
    assert counts["/markers/poses"] == frames


def test_view_without_a_display_is_one_clear_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from markerservo.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code = main(["sim", "chase", "--view", "--out", str(tmp_path), "--duration", "1"])
    err = capsys.readouterr().err
    assert code == 1
    assert "needs a display" in err and "Traceback" not in err
    assert not (tmp_path / "events.jsonl").exists()


def test_backend_reaches_the_runs_detector(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from markerservo.cli import main
    from markerservo.errors import MarkerServoError

    # the chase scene with its marker as a tag36h11, detected by AprilTag 3
    tag = {"id": 0, "size": 0.10, "dictionary": "tag36h11",
           "upright": {"x": 0.61, "y": 0.21, "z": 0.10, "facing_deg": 195}}  # fmt: skip
    cfg = RunConfig("chase", "chase", duration=2.0, out_dir=None, video=False,
                    scene_overrides={"markers": [tag]}, backend="apriltag3")  # fmt: skip
    m = run(cfg).metrics
    assert m["camera_frames"] >= 54 and m["camera_detection_rate"] > 0.9  # 2 s at 30 fps, latency
    # the chase scene's 5X5_250 marker cannot run on AprilTag 3: an error before any output
    out = tmp_path / "run"
    with pytest.raises(MarkerServoError, match=r"DICT_5X5_250.*use backend opencv or auto"):
        run(RunConfig("chase", "chase", duration=2.0, out_dir=out, backend="apriltag3"))
    assert not out.exists()
    assert main(["sim", "chase", "--backend", "quick", "--out", str(out), "--no-video"]) == 1
    err = capsys.readouterr().err
    assert "auto, opencv, apriltag3" in err and err.startswith("error:") and err.count("\n") == 1
    assert not out.exists()
    assert main(["sim", "chase", "--help"]) == 0
    assert "--backend" in capsys.readouterr().out


def test_a_run_reports_the_same_sim_time_with_a_run_directory_or_without(
    tmp_path: Path,
) -> None:
    cfg = RunConfig("chase", "chase", seed=1, duration=3.0, out_dir=None, video=False,
                    profile="ideal")  # fmt: skip
    bare = run(cfg).metrics
    kept = run(replace(cfg, out_dir=tmp_path)).metrics
    assert bare["sim_time_s"] == kept["sim_time_s"] == pytest.approx(3.0, abs=0.05)
    assert json.loads((tmp_path / "metrics.json").read_text())["sim_time_s"] == kept["sim_time_s"]


def test_time_to_goal_is_reported_with_a_run_directory_or_without(tmp_path: Path) -> None:
    """Sweeps write no run directory: their rows still say when the goal was reached."""
    cfg = RunConfig("chase", "chase", seed=1, duration=40.0, out_dir=None, video=False,
                    profile="ideal")  # fmt: skip
    bare = run(cfg).metrics
    kept = run(replace(cfg, out_dir=tmp_path)).metrics
    assert bare["success"] and kept["success"]
    assert bare["time_to_goal_s"] == kept["time_to_goal_s"]
    assert 1.0 < bare["time_to_goal_s"] < bare["sim_time_s"]
