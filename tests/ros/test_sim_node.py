"""The whole loop over DDS: ``sim`` and ``servo chase`` as separate processes (issue 6).

Each test gets its own ROS domain on loopback (tests/ros_helpers.py). The servo never sees
ground truth; the test reads it from ``sim/truth`` to judge where the robot ended. Every
wait is a deadline loop around spin_once; processes are always stopped.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any

import numpy as np
import pytest

from markerservo.runner import DISTANCE_TOLERANCE_M, HEADING_TOLERANCE_RAD
from tests.ros_helpers import NodeProcess, TestNode, requires_ros, ros_domain

pytestmark = [pytest.mark.ros, requires_ros]

SIM = "markerservo.ros.sim_node"
SERVO = "markerservo.ros.servo_node"
D_DESIRED = 0.2  # chase default (seed 000): base_link 0.2 m before the marker
RUN_DEADLINE = 40.0  # s wall; the chase scene reaches STOPPED in ~10 s of sim time
HOLD = 1.5  # s in STOPPED before judging (the robot has come to rest)
WAIT_START = 20.0  # s for a node to start and be discovered


def chase_errors(truth: dict[str, Any], robot: str, marker: str = "0") -> tuple[float, float]:
    """(e_d, e_theta) of ``robot`` to the marker, as runner._true_errors computes them."""
    r = truth["robots"][robot]
    T_wm = np.array(truth["markers"][marker])
    c, s = math.cos(r["theta"]), math.sin(r["theta"])
    dx, dy = T_wm[0, 3] - r["x"], T_wm[1, 3] - r["y"]
    x_r, y_r = c * dx + s * dy, -s * dx + c * dy
    return x_r - D_DESIRED, math.atan2(y_r, x_r)


class Timed:
    """Messages with their arrival time (monotonic), for the watchdog test."""

    def __init__(self) -> None:
        self.items: list[tuple[float, Any]] = []

    def __call__(self, msg: Any) -> None:
        self.items.append((time.monotonic(), msg))

    def after(self, t: float) -> list[tuple[float, Any]]:
        return [(ti, m) for ti, m in self.items if ti >= t]


def is_zero(tw: Any) -> bool:
    return tw.linear.x == 0.0 and tw.linear.y == 0.0 and tw.angular.z == 0.0


def _state(msgs: list[Any]) -> dict[str, Any]:
    return dict(json.loads(msgs[-1].data)) if msgs else {}


def _held_stopped(state: Any, since: list[float]) -> bool:
    s = _state(state.messages)
    if s.get("state") != "STOPPED":
        since[0] = math.nan
        return False
    if math.isnan(since[0]):
        since[0] = time.monotonic()
    return time.monotonic() - since[0] >= HOLD


def _fail(what: str, *procs: NodeProcess) -> None:
    logs = "\n".join(f"--- {' '.join(p.cmd[2:4])}:\n{p.output()[-2500:]}" for p in procs)
    pytest.fail(f"{what}\n{logs}")


def test_sim_and_servo_chase_in_two_processes_end_within_the_chase_thresholds() -> None:
    from geometry_msgs.msg import Twist
    from std_msgs.msg import String

    from markerservo.control.limits import TURTLEBOT3_BURGER
    from markerservo.ros import qos

    with (
        ros_domain() as env,
        NodeProcess(SIM, ["--ros-args", "-p", "scene:=chase"], env) as sim,
        # the servo through the CLI, as a user starts it
        NodeProcess("markerservo", ["ros", "servo", "chase"], env) as servo,
        TestNode("probe", env) as tn,
    ):
        truth = tn.collect(String, "/sim/truth")
        state = tn.collect(String, "/servo/state")
        cmds = tn.collect(Twist, "/cmd_vel", qos.command_qos())
        since = [math.nan]
        alive = lambda: sim.alive() and servo.alive()  # noqa: E731
        if not tn.spin_until(lambda: _held_stopped(state, since), RUN_DEADLINE, alive=alive):
            _fail(
                f"the servo did not hold STOPPED; last state {_state(state.messages)}", sim, servo
            )
        final = json.loads(truth.messages[-1].data)
        e_d, e_th = chase_errors(final, final["controlled"])
        assert abs(e_d) < DISTANCE_TOLERANCE_M, (e_d, final)
        assert abs(e_th) < HEADING_TOLERANCE_RAD, (math.degrees(e_th), final)
        assert final["collisions"][final["controlled"]] == 0
        moving = [c for c in cmds.messages if not is_zero(c)]
        assert len(moving) > 30  # the robot was driven over DDS, not just placed
        lim = TURTLEBOT3_BURGER
        assert all(abs(c.linear.x) <= lim.v_max and abs(c.angular.z) <= lim.w_max for c in moving)
        # the servo stopped on its goal, and on SIGINT it still says so
        servo.stop()
        assert servo.proc is not None and servo.proc.returncode == 0, servo.output()[-2000:]


def test_cutting_the_image_stream_brings_a_zero_twist_within_the_watchdog_time() -> None:
    """Images cut (the sim's publish_images parameter) -> zero Twist within image_timeout;
    images back -> driving again; SIGTERM -> one more zero Twist before the node exits."""
    from geometry_msgs.msg import Twist
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from std_msgs.msg import String

    from markerservo.ros import qos

    timeout = 0.5  # the default image_timeout, given explicitly
    margin = 0.5  # DDS delivery + the 50 ms watchdog period, on a loaded CI machine
    with (
        ros_domain() as env,
        NodeProcess(SIM, [], env) as sim,
        NodeProcess(
            SERVO, ["chase", "--ros-args", "-p", f"image_timeout:={timeout}"], env
        ) as servo,
        TestNode("probe", env) as tn,
    ):
        timed = Timed()
        tn.node.create_subscription(Twist, "/cmd_vel", timed, qos.command_qos())
        state = tn.collect(String, "/servo/state")
        alive = lambda: sim.alive() and servo.alive()  # noqa: E731
        params = AsyncParameterClient(tn.node, "/markerservo_sim")

        def set_images(on: bool) -> float:
            if not params.wait_for_services(timeout_sec=10.0):
                _fail("the sim's parameter service did not appear", sim, servo)
            fut = params.set_parameters([Parameter("publish_images", value=on)])
            if not tn.spin_until(fut.done, 10.0, alive=alive):
                _fail("set_parameters did not answer", sim, servo)
            assert fut.result().results[0].successful
            return time.monotonic()

        def driving_after(t: float) -> bool:
            return sum(not is_zero(m) for _, m in timed.after(t)) >= 5

        if not tn.spin_until(lambda: driving_after(0.0), 30.0, alive=alive):
            _fail("the servo never drove the robot", sim, servo)
        t_cut = set_images(False)
        if not tn.spin_until(
            lambda: any(is_zero(m) for _, m in timed.after(t_cut)), 10.0, alive=alive
        ):
            _fail("no zero Twist after the images stopped", sim, servo)
        t_zero = next(t for t, m in timed.after(t_cut) if is_zero(m))
        assert t_zero - t_cut < timeout + margin, f"zero Twist {t_zero - t_cut:.3f} s after the cut"
        tn.spin_until(lambda: _state(state.messages).get("watchdog") == "no_image", 5.0)
        assert _state(state.messages)["watchdog"] == "no_image"
        # After the zero the watchdog holds: nothing but zeros while the camera is off.
        tn.spin_until(lambda: False, 0.5)
        assert all(is_zero(m) for t, m in timed.after(t_zero))

        t_on = set_images(True)
        if not tn.spin_until(lambda: driving_after(t_on), 15.0, alive=alive):
            _fail("the servo did not drive again when the images came back", sim, servo)
        n = len(timed.items)
        assert servo.proc is not None
        servo.proc.terminate()  # SIGTERM, as systemd / ros2 launch send
        tn.spin_until(lambda: not servo.alive() and len(timed.items) > n, 10.0)
        assert servo.proc.wait(5) == 0, servo.output()[-2000:]
        tn.spin_until(lambda: False, 0.3)  # anything still in flight
        assert is_zero(timed.items[-1][1]), "the last command before exit was not zero"


def test_two_robots_in_namespaces_each_reach_their_goal_without_crosstalk() -> None:
    """/robot1 and /robot2, each with its own sim and servo, in one ROS graph."""
    from geometry_msgs.msg import Twist
    from std_msgs.msg import String

    from markerservo.ros import qos

    robots = {"robot1": 0, "robot2": 1}  # namespace -> sim seed (different noise)
    with ros_domain() as env, TestNode("probe", env) as tn:
        procs: list[NodeProcess] = []
        try:
            for ns, seed in robots.items():
                for module, args in (
                    (SIM, ["--ros-args", "-p", f"seed:={seed}"]),
                    (SERVO, ["chase", "--ros-args"]),
                ):
                    p = NodeProcess(module, [*args, "-r", f"__ns:=/{ns}"], env)
                    procs.append(p.__enter__())
            truth = {ns: tn.collect(String, f"/{ns}/sim/truth") for ns in robots}
            state = {ns: tn.collect(String, f"/{ns}/servo/state") for ns in robots}
            cmds = {ns: tn.collect(Twist, f"/{ns}/cmd_vel", qos.command_qos()) for ns in robots}
            root = tn.collect(Twist, "/cmd_vel", qos.command_qos())
            since = {ns: [math.nan] for ns in robots}

            def both() -> bool:
                return all([_held_stopped(state[ns], since[ns]) for ns in robots])

            alive = lambda: all(p.alive() for p in procs)  # noqa: E731
            if not tn.spin_until(both, 55.0, alive=alive):
                _fail(
                    "both robots did not hold STOPPED: "
                    + str({ns: _state(state[ns].messages).get("state") for ns in robots}),
                    *procs,
                )
            for ns in robots:
                final = json.loads(truth[ns].messages[-1].data)
                e_d, e_th = chase_errors(final, final["controlled"])
                assert abs(e_d) < DISTANCE_TOLERANCE_M and abs(e_th) < HEADING_TOLERANCE_RAD
                assert sum(not is_zero(c) for c in cmds[ns].messages) > 30
                # exactly one servo commands each robot, and one sim listens
                assert tn.node.count_publishers(f"/{ns}/cmd_vel") == 1
                assert tn.node.count_subscribers(f"/{ns}/cmd_vel") >= 1
                assert tn.node.count_publishers(f"/{ns}/camera/image_raw") == 1
            assert root.messages == []  # nothing leaked into the root namespace
            assert tn.node.count_publishers("/cmd_vel") == 0
            names = {n for n, _ in tn.node.get_topic_names_and_types()}
            assert {"/robot1/cmd_vel", "/robot2/cmd_vel"} <= names
            # (/cmd_vel itself exists: the probe subscribes it to catch leaks)
            assert not names & {"/servo/state", "/sim/truth", "/camera/image_raw", "/odom"}
        finally:
            for p in procs:
                p.__exit__(None, None, None)


def test_sim_publishes_camera_odometry_and_never_acts_on_a_stale_command() -> None:
    """One Twist moves the robot; 0.5 s later (cmd_timeout) the sim stops it on its own."""
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import CameraInfo, Image
    from std_msgs.msg import String

    from markerservo.ros import qos

    with (
        ros_domain() as env,
        NodeProcess(SIM, ["--ros-args", "-p", "cmd_timeout:=0.5"], env) as sim,
        TestNode("probe", env) as tn,
    ):
        truth = tn.collect(String, "/sim/truth")
        images = tn.collect(Image, "/camera/image_raw", qos.sensor_qos())
        infos = tn.collect(CameraInfo, "/camera/camera_info", qos.sensor_qos())
        odom = tn.collect(Odometry, "/odom", qos.sensor_qos())
        pub = tn.publisher(Twist, "/cmd_vel", qos.command_qos())
        ready = lambda: images.messages and infos.messages and odom.messages and truth.messages  # noqa: E731
        if not tn.spin_until(ready, WAIT_START, alive=sim.alive):
            _fail("the sim published nothing", sim)
        img, info = images.messages[-1], infos.messages[-1]
        assert (img.width, img.height, img.encoding) == (640, 480, "bgr8")
        assert img.header.frame_id == info.header.frame_id == "front_optical_frame"
        assert info.k[0] > 0 and (info.width, info.height) == (640, 480)
        assert (odom.messages[-1].header.frame_id, odom.messages[-1].child_frame_id) == (
            "odom",
            "base_link",
        )
        # subscription matched before the one command is sent
        tn.spin_until(lambda: pub.get_subscription_count() > 0, WAIT_START)
        tw = Twist()
        tw.angular.z = 1.0
        pub.publish(tw)

        def robot() -> dict[str, Any]:
            t = json.loads(truth.messages[-1].data)
            return dict(t["robots"][t["controlled"]])

        assert tn.spin_until(lambda: robot()["w"] > 0.5, 5.0), "the Twist did not turn the robot"
        n = len(truth.messages)
        assert tn.spin_until(lambda: robot()["w"] == 0.0, 5.0), "the stale command kept driving"
        stopped_after = [json.loads(m.data)["time"] for m in truth.messages[n:]]
        turning = [
            json.loads(m.data)["time"]
            for m in truth.messages
            if json.loads(m.data)["robots"]["tb3"]["w"] > 0
        ]
        # it turned for about cmd_timeout (plus the ramp down), not until a new command
        assert turning[-1] - turning[0] < 1.2, (turning[0], turning[-1], stopped_after[:1])
