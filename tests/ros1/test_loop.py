"""Seed 002 on ROS 1 (issue 17): a real roscore, ``markerservo ros1 sim`` and
``markerservo ros1 servo`` in two processes closing the loop over TCPROS, judged on the
simulator's ground truth with the behaviours' own thresholds (as tests/ros/ do over DDS)."""

from __future__ import annotations

import math
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from markerservo.cli import main
from tests.ros1.helpers import Probe, node, require_ros1, roscore

pytestmark = [pytest.mark.ros1]

# seed 002: reach within 5 cm of the target, park within 5 deg of its heading
POSITION_TOLERANCE_M = 0.05
HEADING_TOLERANCE_RAD = math.radians(5.0)
# seed 000: stop 0.2 m before the marker within 5 cm / 10 deg
D_DESIRED = 0.2
CHASE_DISTANCE_M = 0.05
CHASE_HEADING_RAD = math.radians(10.0)
OVERHEAD_DEADLINE = 150.0  # s wall; the arena takes ~30 s of sim time, paced to real time
CHASE_DEADLINE = 60.0


@pytest.fixture(autouse=True)
def _ros1() -> None:
    require_ros1()


def park_errors(truth: dict[str, Any], marker: str = "1") -> tuple[float, float]:
    """Robot base to the target marker's floor position (m), heading to its x axis (rad)."""
    r = truth["robots"][truth["controlled"]]
    T = np.array(truth["markers"][marker])
    d = math.hypot(r["x"] - T[0, 3], r["y"] - T[1, 3])
    return d, math.remainder(r["theta"] - math.atan2(T[1, 0], T[0, 0]), 2 * math.pi)


def chase_errors(truth: dict[str, Any], marker: str = "0") -> tuple[float, float]:
    """Distance error of base_link to d_desired before the marker, and its bearing."""
    r = truth["robots"][truth["controlled"]]
    T = np.array(truth["markers"][marker])
    dx, dy = T[0, 3] - r["x"], T[1, 3] - r["y"]
    bearing = math.remainder(math.atan2(dy, dx) - r["theta"], 2 * math.pi)
    return math.hypot(dx, dy) - D_DESIRED, bearing


def is_zero(m: dict[str, Any] | None) -> bool:
    return m is not None and m["v"] == 0.0 and m["vy"] == 0.0 and m["w"] == 0.0


def test_overhead_nav_parks_over_tcpros_within_seed_002s_thresholds(tmp_path: Path) -> None:
    assert main(["sim", "render", "overhead_arena", "--out", str(tmp_path)]) == 0
    extrinsics = tmp_path / "overhead_extrinsics.yaml"
    with roscore(tmp_path) as env:
        probe = Probe(
            env,
            ["/sim/truth:String", "/servo/state:String", "/cmd_vel:Twist",
             "/estimated_pose:PoseStamped"],
        )  # fmt: skip
        sim = node(["sim", "_scene:=overhead_arena"], env)
        servo = node(
            ["servo", "overhead-nav", f"_extrinsics_file:={extrinsics}",
             "_estimated_pose_topic:=/estimated_pose"],
            env,
        )  # fmt: skip
        try:

            def done() -> bool:
                s = probe.last("/servo/state")
                return bool(s and s.get("done")) or not (sim.alive() and servo.alive())

            if not probe.wait(done, OVERHEAD_DEADLINE) or not (sim.alive() and servo.alive()):
                pytest.fail(
                    f"overhead-nav did not finish; last state {probe.last('/servo/state')}\n"
                    f"sim:\n{sim.output()}\nservo:\n{servo.output()}"
                )
            # the closing zero command reaches the robot: wait for a truth step after it
            stop_rx = next(
                r["rx"] for r in reversed(probe.messages("/cmd_vel")) if is_zero(r["msg"])
            )
            probe.wait(lambda: any(r["rx"] > stop_rx + 0.2 for r in probe.messages("/sim/truth")), 5)
            final_state = probe.last("/servo/state")
            assert final_state is not None and final_state["success"], final_state
            final = probe.last("/sim/truth")
            assert final is not None
            e_d, e_th = park_errors(final)
            print(f"overhead-nav over TCPROS: {100 * e_d:.1f} cm, {math.degrees(e_th):.1f} deg")
            assert e_d < POSITION_TOLERANCE_M, (e_d, final)
            assert abs(e_th) < HEADING_TOLERANCE_RAD, (math.degrees(e_th), final)
            assert final["collisions"][final["controlled"]] == 0
            cmds = [r["msg"] for r in probe.messages("/cmd_vel")]
            assert sum(1 for c in cmds if c["v"] != 0.0) > 30  # driven over TCPROS
            assert all(abs(c["v"]) <= 0.22 + 1e-9 and abs(c["w"]) <= 2.84 + 1e-9 for c in cmds)

            # seed 002's /estimated_pose: the robot's measured floor pose, against the truth
            truths = probe.messages("/sim/truth")
            poses = probe.messages("/estimated_pose")
            assert len(poses) > 100, len(poses)
            errs = []
            for p in poses[::10]:
                est = p["msg"]
                t = min(truths, key=lambda r: abs(r["msg"]["stamp"] - est["stamp"]))["msg"]
                r = t["robots"][t["controlled"]]
                errs.append(math.hypot(est["x"] - r["x"], est["y"] - r["y"]))
                assert est["frame"] == "map" and math.isfinite(est["yaw"])
            print(f"estimated_pose vs truth: median {100 * float(np.median(errs)):.1f} cm")
            assert float(np.median(errs)) < 0.05, errs
        finally:
            servo_code = servo.stop()
            sim.stop()
            probe.close()
        assert servo_code == 0, servo.output()


def test_chase_over_tcpros_stops_within_seed_000s_band(tmp_path: Path) -> None:
    with roscore(tmp_path) as env:
        probe = Probe(env, ["/sim/truth:String", "/servo/state:String", "/cmd_vel:Twist"])
        sim = node(["sim", "_scene:=chase"], env)
        servo = node(["servo", "chase"], env)
        try:

            def stopped() -> bool:
                s = probe.last("/servo/state")
                return bool(s and s.get("state") == "STOPPED") or not servo.alive()

            if not probe.wait(stopped, CHASE_DEADLINE) or not servo.alive():
                pytest.fail(
                    f"chase did not stop; last state {probe.last('/servo/state')}\n"
                    f"servo:\n{servo.output()}\nsim:\n{sim.output()}"
                )
            last_rx = probe.messages("/cmd_vel")[-1]["rx"]
            probe.wait(lambda: any(r["rx"] > last_rx + 0.2 for r in probe.messages("/sim/truth")), 5)
            final = probe.last("/sim/truth")
            assert final is not None
            e_d, e_th = chase_errors(final)
            print(f"chase over TCPROS: e_d {100 * e_d:.1f} cm, bearing {math.degrees(e_th):.1f} deg")
            assert abs(e_d) < CHASE_DISTANCE_M, (e_d, final)
            assert abs(e_th) < CHASE_HEADING_RAD, (math.degrees(e_th), final)
            cmds = [r["msg"] for r in probe.messages("/cmd_vel")]
            assert sum(1 for c in cmds if c["v"] > 0.0) > 20
            assert all(abs(c["v"]) <= 0.22 + 1e-9 and abs(c["w"]) <= 2.84 + 1e-9 for c in cmds)
        finally:
            servo.stop()
            sim.stop()
            probe.close()


def test_sigint_while_driving_leaves_a_zero_twist_as_the_last_command(tmp_path: Path) -> None:
    with roscore(tmp_path) as env:
        probe = Probe(env, ["/cmd_vel:Twist"])
        sim = node(["sim", "_scene:=chase"], env)
        servo = node(["servo", "chase"], env)
        try:
            moving = lambda: sum(  # noqa: E731
                1 for r in probe.messages("/cmd_vel") if r["msg"]["v"] > 0.0
            ) >= 15 or not servo.alive()
            assert probe.wait(moving, CHASE_DEADLINE) and servo.alive(), servo.output()
            code = servo.stop(signal.SIGINT)
            assert code == 0, servo.output()
            assert "zero velocity published on shutdown" in servo.output()
            cmds = [r["msg"] for r in probe.messages("/cmd_vel")]
            assert is_zero(cmds[-1]), cmds[-3:]
            assert cmds[-2]["v"] > 0.0, cmds[-3:]  # it was driving until the signal
        finally:
            servo.stop()
            sim.stop()
            probe.close()


def test_cutting_the_images_brings_a_zero_twist_within_the_watchdog_time(tmp_path: Path) -> None:
    timeout = 0.5  # the ROS 2 servo's default image_timeout
    with roscore(tmp_path) as env:
        probe = Probe(env, ["/cmd_vel:Twist", "/servo/state:String"])
        sim = node(["sim", "_scene:=chase"], env)
        servo = node(["servo", "chase", f"_image_timeout:={timeout}"], env)
        try:
            moving = lambda: any(  # noqa: E731
                r["msg"]["v"] > 0.0 for r in probe.messages("/cmd_vel")
            ) or not servo.alive()
            assert probe.wait(moving, CHASE_DEADLINE) and servo.alive(), servo.output()
            cut = subprocess.run(
                ["rosparam", "set", "/markerservo_sim/publish_images", "false"],
                env=env, capture_output=True, text=True, timeout=20,
            )  # fmt: skip
            assert cut.returncode == 0, cut.stderr
            t_cut = time.time()
            n = len(probe.messages("/cmd_vel"))

            def zero_after_cut() -> bool:
                return any(is_zero(r["msg"]) for r in probe.messages("/cmd_vel")[n:])

            assert probe.wait(zero_after_cut, 5.0), probe.messages("/cmd_vel")[-5:]
            first_zero = next(r for r in probe.messages("/cmd_vel")[n:] if is_zero(r["msg"]))
            # the sim notices within its 0.2 s poll, the watchdog within timeout + period
            delay = first_zero["rx"] - t_cut
            print(f"images cut -> zero Twist after {1000 * delay:.0f} ms")
            assert delay < timeout + 0.2 + 0.05 + 0.25, delay
            state = probe.last("/servo/state")
            assert probe.wait(
                lambda: (probe.last("/servo/state") or {}).get("watchdog") == "no_image", 5.0
            ), state
            # nothing but zero until images come back
            after = probe.messages("/cmd_vel")[n:]
            k = after.index(first_zero)
            assert all(is_zero(r["msg"]) for r in after[k:]), after[k:]
        finally:
            servo.stop()
            sim.stop()
            probe.close()

