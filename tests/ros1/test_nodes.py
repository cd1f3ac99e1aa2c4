"""The ROS 1 nodes on their own (issue 17): bad input never moves the robot, the detector's
poses, parameters and remapping the ROS 1 way, and the one-line error without ROS 1.

Images come from ``probe.py`` (a marker rendered 1 m ahead of a 640x480 camera), over a
real roscore and TCPROS; the servo's answers are read back by the same probe."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.ros1.helpers import Probe, node, require_ros1, roscore

pytestmark = [pytest.mark.ros1]

V_MAX, W_MAX = 0.22, 2.84  # TurtleBot3 Burger (seed 000/002 limits)


@pytest.fixture(autouse=True)
def _ros1() -> None:
    require_ros1()


def drive_until(probe: Probe, pred: Any, kind: str = "good", tries: int = 200, **kw: Any) -> bool:
    """Publish images of ``kind`` until ``pred()`` holds (each answered before the next)."""
    for _ in range(tries):
        probe.command("image", kind=kind, **kw)
        if probe.wait(pred, 0.05):
            return True
    return False


def test_bad_input_is_one_warning_each_and_never_a_nan_or_stale_command(tmp_path: Path) -> None:
    with roscore(tmp_path) as env:
        probe = Probe(env, ["/cmd_vel:Twist", "/servo/state:String"], camera=True)
        servo = node(["servo", "chase", "_lost_target_timeout:=1000.0"], env)
        try:
            # connections are made asynchronously: publish until the servo answers
            ok = drive_until(probe, lambda: any(
                r["msg"]["v"] > 0 for r in probe.messages("/cmd_vel")))  # fmt: skip
            assert ok, servo.output()
            bad = {
                "bad_encoding": "unsupported image encoding 'yuv422_weird'",
                "truncated": "image data is 460800 bytes for step 1920",
                "short_step": "step 10 x height 480",
                "nan_info": "ignoring CameraInfo: CameraInfo K contains NaN or inf",
                "nan_odom": "ignoring odometry: odometry twist is not finite",
            }
            # each cause three times, then until the servo has said so (rospy's queue of 1
            # may drop an input that a newer one replaced before its callback ran)
            for kind, text in bad.items():
                for _ in range(3):
                    probe.command("image", kind=kind)
                said = lambda text=text: text in servo.output(100000)  # noqa: E731
                assert drive_until(probe, said, kind=kind, tries=50), (kind, servo.output())
            for age, text in ((2.0, "s old (max_image_age 0.3 s)"), (-2.0, "in the future")):
                for _ in range(3):
                    probe.command("image", kind="good", age=age)
                said = lambda text=text: text in servo.output(100000)  # noqa: E731
                assert drive_until(probe, said, kind="good", age=age, tries=50), servo.output()
                bad[f"age {age}"] = text
            # only bad images from now on: the watchdog stops the robot, once
            n = len(probe.messages("/cmd_vel"))
            stopped = lambda: any(  # noqa: E731
                r["msg"]["v"] == 0.0 and r["msg"]["w"] == 0.0
                for r in probe.messages("/cmd_vel")[n - 1 :]
            )
            assert drive_until(probe, stopped, kind="truncated"), probe.messages("/cmd_vel")[-5:]
            assert probe.wait(
                lambda: "not acting on an image" in servo.output(20000), 5
            ), servo.output()
            cmds = [r["msg"] for r in probe.messages("/cmd_vel")]
            for c in cmds:
                assert all(math.isfinite(c[k]) for k in ("v", "vy", "w")), c
                assert abs(c["v"]) <= V_MAX + 1e-9 and abs(c["w"]) <= W_MAX + 1e-9, c
            # after the stop: nothing but zero while only bad images arrive
            k = max(i for i, c in enumerate(cmds) if c["v"] != 0.0 or c["w"] != 0.0)
            assert all(c == {"v": 0.0, "vy": 0.0, "w": 0.0} for c in cmds[k + 1 :])
            assert k + 1 < len(cmds)
            log = servo.output(100000)
            for kind, text in bad.items():
                assert log.count(text) == 1, (kind, text, log[-3000:])
            assert servo.alive()
            watchdog = lambda: (probe.last("/servo/state") or {}).get("watchdog")  # noqa: E731
            assert probe.wait(lambda: watchdog() == "no_image", 5), probe.last("/servo/state")
        finally:
            servo.stop()
            probe.close()


def test_detector_publishes_the_rendered_marker_pose(tmp_path: Path) -> None:
    with roscore(tmp_path) as env:
        probe = Probe(
            env, ["/markers/poses:PoseArray", "/markers/pose_0:PoseStamped",
                  "/markers/detections:String"], camera=True,
        )  # fmt: skip
        det = node(["detector", "_marker_size:=0.1"], env)
        try:
            ok = drive_until(probe, lambda: bool(probe.messages("/markers/pose_0")))
            assert ok, det.output()
            pose = probe.last("/markers/pose_0")
            assert pose is not None and pose["frame"] == "camera_optical_frame"
            # rendered 1 m straight ahead (tests/synthetic.py pose_facing(0, 0, 1))
            assert abs(pose["z"] - 1.0) < 0.02 and abs(pose["x"]) < 0.01, pose
            arr = probe.last("/markers/poses")
            assert arr is not None and len(arr["positions"]) == 1
            js = probe.last("/markers/detections")
            assert isinstance(js, dict) and js["markers"][0]["id"] == 0
        finally:
            det.stop()
            probe.close()


def test_private_params_and_namespace_the_ros1_way(tmp_path: Path) -> None:
    """``_behavior_params/d_desired:=0.4`` and ``__ns:=/robot1`` as rosrun takes them."""
    params = tmp_path / "servo.yaml"
    params.write_text("image_timeout: 0.7\nbehavior_params:\n  d_desired: 0.3\n")
    with roscore(tmp_path) as env:
        probe = Probe(env, ["/robot1/cmd_vel:Twist", "/robot1/servo/state:String"], camera=True)
        servo = node(
            ["servo", "chase", "--params-file", str(params), "__ns:=/robot1",
             "_behavior_params/d_desired:=0.4", "camera/image_raw:=/camera/image_raw",
             "camera/camera_info:=/camera/camera_info"],
            env,
        )  # fmt: skip
        try:
            ok = drive_until(probe, lambda: bool(probe.messages("/robot1/cmd_vel")))
            assert ok, servo.output()
            got = subprocess.run(
                ["rosparam", "get", "/robot1/markerservo_servo"],
                env=env, capture_output=True, text=True, timeout=20,
            )  # fmt: skip
            server = yaml.safe_load(got.stdout)
            assert server["behavior_params"]["d_desired"] == 0.4, got  # the command line wins
            assert server["image_timeout"] == 0.7, got  # from the file
            assert server["max_image_age"] == 0.3, got  # the default, shown to rosparam
            assert probe.wait(lambda: probe.last("/robot1/servo/state") is not None, 5)
            state = probe.last("/robot1/servo/state")
            assert state is not None
            # the marker is 1 m ahead of the camera, which sits 4 cm ahead of base_link
            # (TurtleBot3 mount): e_d = x_R - d_desired = 1.04 - 0.4 (not - 0.2, not - 0.3)
            e_d = state["telemetry"]["distance_error_m"]
            assert abs(e_d - (1.04 - 0.4)) < 0.03, state
        finally:
            servo.stop()
            probe.close()


def test_unknown_behaviour_parameter_is_one_line_and_exit_1(tmp_path: Path) -> None:
    with roscore(tmp_path) as env:
        servo = node(["servo", "chase", "_behavior_params/d_desird:=0.4"], env)
        code = servo.proc.wait(60)
        out = servo.output()
        assert code == 1, out
        assert "has no parameter(s) d_desird" in out and "Traceback" not in out, out


def test_without_ros1_the_command_names_the_apt_command(tmp_path: Path) -> None:
    env = {
        **os.environ,
        "MARKERSERVO_ROS1_DIST": str(tmp_path / "no-dist-packages"),
        "MARKERSERVO_ROS1_LINKS": str(tmp_path / "links"),
    }
    for cmd in (["servo", "chase"], ["sim"], ["detector"]):
        p = node(cmd, env)
        code = p.proc.wait(60)
        out = p.output().strip()
        assert code == 1, out
        assert len(out.splitlines()) == 1, out
        assert "apt-get install" in out and "python3-rospy" in out and "ros-core" in out, out


def test_the_cli_module_imports_no_ros_numpy_or_opencv() -> None:
    code = (
        "import sys, markerservo.cli.ros1\n"
        "bad = [m for m in ('rospy', 'numpy', 'cv2', 'sensor_msgs') if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
