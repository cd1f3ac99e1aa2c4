"""The servo node over DDS with a test node as the camera: params YAML (behaviour parameters
included), TwistStamped answering the image stamp, stale images ignored, bad parameters."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from tests.ros_helpers import ROOT, NodeProcess, TestNode, requires_ros, ros_domain, ros_env
from tests.synthetic import Placed, pose_facing, render, test_camera

pytestmark = [pytest.mark.ros, requires_ros]

SERVO = "markerservo.ros.servo_node"
WAIT = 20.0


def _state(c: Any) -> dict[str, Any]:
    return dict(json.loads(c.messages[-1].data)) if c.messages else {}


def test_params_file_twist_stamped_and_behaviour_parameters(tmp_path: Path) -> None:
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import CameraInfo, Image
    from std_msgs.msg import String

    from markerservo.ros import convert, qos

    params = tmp_path / "servo.yaml"
    params.write_text(
        "/**/markerservo_servo:\n"
        "  ros__parameters:\n"
        "    twist_stamped: true\n"
        "    cmd_frame_id: base_footprint\n"
        "    camera_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n"
        "    state_period: 0.2\n"
        "    behavior_params:\n"
        "      d_desired: 0.3\n"
    )
    cam = test_camera()
    # 1 m straight ahead of a camera at the base origin: x_R = 1, so e_d = 1 - 0.3
    img = render([Placed("DICT_5X5_250", 4, 0.10, pose_facing(0.0, 0.0, 1.0))], cam)
    with (
        ros_domain() as env,
        NodeProcess(
            SERVO, ["chase", "--params-file", str(params), "--ros-args", "-r", "__ns:=/tb3"], env
        ) as servo,
        TestNode("camera", env) as tn,
    ):
        pub_img = tn.publisher(Image, "/tb3/camera/image_raw", qos.sensor_qos())
        pub_info = tn.publisher(CameraInfo, "/tb3/camera/camera_info", qos.sensor_qos())
        cmds = tn.collect(TwistStamped, "/tb3/cmd_vel", qos.command_qos())
        state = tn.collect(String, "/tb3/servo/state")
        clock = tn.node.get_clock()
        sent: list[Any] = []
        age = [0.0]

        def publish() -> None:
            t = clock.now().nanoseconds - int(age[0] * 1e9)
            header = convert.make_header(
                "camera_optical_frame", Time(sec=t // 10**9, nanosec=t % 10**9)
            )
            pub_info.publish(convert.model_to_camera_info(cam, header))
            pub_img.publish(convert.numpy_to_image(img, "mono8", header))
            sent.append((header.stamp.sec, header.stamp.nanosec))

        def tracking() -> bool:
            tel = _state(state).get("telemetry", {})
            return len(cmds.messages) >= 5 and tel.get("distance_error_m") is not None

        if not tn.spin_until(tracking, WAIT, step=publish, alive=servo.alive):
            pytest.fail(f"no TwistStamped / telemetry; servo output:\n{servo.output()[-3000:]}")
        s = _state(state)
        assert s["behavior"] == "chase" and s["state"] == "TRACK"
        assert s["telemetry"]["distance_error_m"] == pytest.approx(0.7, abs=0.02)
        last = cmds.messages[-1]
        assert last.header.frame_id == "base_footprint"
        assert (last.header.stamp.sec, last.header.stamp.nanosec) in sent  # exactly the image's
        assert 0.0 < last.twist.linear.x <= 0.22  # saturated at the TurtleBot3's 0.22 m/s
        assert last.twist.linear.y == 0.0

        # Images 2 s old (max_image_age 0.3 s by default) are not acted on.
        n_cmds, n_sent = len(cmds.messages), len(sent)
        age[0] = 2.0
        tn.spin_until(
            lambda: _state(state).get("errors", {}).get("stale_image", 0) >= 3,
            WAIT,
            step=publish,
            alive=servo.alive,
        )
        stale = set(sent[n_sent:])
        assert _state(state)["errors"]["stale_image"] >= 3
        answered = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in cmds.messages[n_cmds:]}
        assert not answered & stale  # none of the stale images produced a command


def _run_servo(args: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", SERVO, *args],
        env=ros_env(),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["dance"], "unknown behaviour 'dance'"),
        (["chase", "--ros-args", "-p", "behavior_params.d_desired:=abc"], "d_desired"),
        (["chase", "--ros-args", "-p", "behavior_params.bogus:=1"], "no parameter(s) bogus"),
        (["chase", "--ros-args", "-p", "robot_type:=segway"], "robot type 'segway'"),
        (["chase", "--ros-args", "-p", "image_timeout:=0.0"], "image_timeout must be > 0"),
    ],
)
def test_bad_parameters_stop_the_node_with_one_line(args: list[str], message: str) -> None:
    r = _run_servo(args)
    assert r.returncode == 1, r.stdout + r.stderr
    assert message in r.stderr and "Traceback" not in r.stderr


def test_help_lists_parameters() -> None:
    r = _run_servo(["--help"])
    assert r.returncode == 0
    for name in ("twist_stamped", "image_timeout", "max_image_age", "camera_pose", "behavior"):
        assert name in r.stdout
    sim = subprocess.run(
        [sys.executable, "-m", "markerservo.ros.sim_node", "--help"],
        env=ros_env(),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert sim.returncode == 0 and "cmd_timeout" in sim.stdout and "publish_images" in sim.stdout


def test_sim_cli_reports_an_unknown_scene_in_one_line() -> None:
    r = subprocess.run(
        [sys.executable, "-m", "markerservo", "ros", "sim", "--ros-args", "-p", "scene:=nowhere"],
        env=ros_env(),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 1, r.stdout + r.stderr
    assert "nowhere" in r.stderr and "Traceback" not in r.stderr
