"""ROS 1 arguments and private parameters, without ROS (pure functions; issue 17)."""

from __future__ import annotations

from pathlib import Path

import pytest

from markerservo.cli import main
from markerservo.errors import MarkerServoError
from markerservo.ros.servo_core import ServoConfig
from markerservo.ros1 import config, params


def test_only_name_value_arguments_pass() -> None:
    args = ["_marker_size:=0.1", "cmd_vel:=/robot/cmd_vel", "__ns:=/robot1"]
    assert params.check_args(args) == args
    for bad in ("--ros-args", "-p", "marker_size", ":=x"):
        with pytest.raises(MarkerServoError, match="NAME:=VALUE"):
            params.check_args([bad])


def test_private_values_fill_the_ros2_dataclasses_with_their_type_checks() -> None:
    values = {
        "marker_size": 1,  # YAML int for a float: accepted, as from a params file
        "camera_pose": [0.04, 0, 0.1, 0, 0, 0],
        "estimated_pose_topic": "/estimated_pose",
        "behavior_params": {"d_desired": 0.4},
        "typo_param": 3,
    }
    (cfg, opts), groups, unknown = params.split(
        values, (ServoConfig, config.Ros1Options), nested=("behavior_params",)
    )
    assert cfg.marker_size == 1.0 and cfg.camera_pose == (0.04, 0.0, 0.1, 0.0, 0.0, 0.0)
    assert opts.estimated_pose_topic == "/estimated_pose"
    assert groups == {"behavior_params": {"d_desired": 0.4}}
    assert unknown == ["typo_param"]
    assert params.effective(cfg)["camera_pose"] == [0.04, 0.0, 0.1, 0.0, 0.0, 0.0]
    with pytest.raises(MarkerServoError, match="image_timeout"):
        params.split({"image_timeout": "soon"}, (ServoConfig,))
    with pytest.raises(MarkerServoError, match="image_timeout must be > 0"):
        params.split({"image_timeout": 0.0}, (ServoConfig,))


def test_params_file(tmp_path: Path) -> None:
    f = tmp_path / "servo.yaml"
    f.write_text("image_timeout: 0.7\nbehavior_params:\n  d_desired: 0.3\n")
    assert params.load_params_file(f) == {"image_timeout": 0.7, "behavior_params": {"d_desired": 0.3}}
    f.write_text("- not a mapping\n")
    with pytest.raises(MarkerServoError, match="must be a mapping"):
        params.load_params_file(f)
    with pytest.raises(MarkerServoError, match="does not exist"):
        params.load_params_file(tmp_path / "missing.yaml")


def test_params_command_lists_each_node(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["ros1", "params", "servo"]) == 0
    out = capsys.readouterr().out
    assert "_image_timeout" in out and "_estimated_pose_topic" in out
    assert "_publish_tf" in out and "ROS 2 only" in out
    assert main(["ros1", "params", "sim"]) == 0
    assert "_scene" in capsys.readouterr().out
    assert main(["ros1", "params", "nope"]) == 1


def test_a_process_with_ros2_messages_is_refused_in_one_line() -> None:
    """ROS 1's sensor_msgs would be shadowed by (or shadow) the ROS 2 wheel's of that name."""
    import subprocess
    import sys

    code = (
        "import sensor_msgs.msg\n"
        "from markerservo.errors import MarkerServoError\n"
        "from markerservo.ros1._rospy import activate\n"
        "try:\n    activate()\nexcept MarkerServoError as exc:\n    print(exc)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert "ROS 1 and ROS 2 messages cannot share a process" in out.stdout, out
