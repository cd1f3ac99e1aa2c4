"""Seed 002 over ROS 2: ``ros sim`` on the overhead arena and ``ros servo overhead-nav`` as
two processes, the servo fed by the fixed overhead camera (its CameraInfo and the
extrinsics file ``sim render`` writes), judged on the simulator's ground truth."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from markerservo.cli import main
from tests.ros_helpers import NodeProcess, TestNode, requires_ros, ros_domain

pytestmark = [pytest.mark.ros, requires_ros]

SIM = "markerservo.ros.sim_node"
RUN_DEADLINE = 150.0  # s wall; the arena takes ~30 s of sim time, paced to real time
# seed 002: reach within 5 cm of the target, park within 5 deg of its heading
POSITION_TOLERANCE_M = 0.05
HEADING_TOLERANCE_RAD = math.radians(5.0)


def park_errors(truth: dict[str, Any], marker: str = "1") -> tuple[float, float]:
    """Robot base to the target marker's floor position (m), heading to its x axis (rad)."""
    r = truth["robots"][truth["controlled"]]
    T = np.array(truth["markers"][marker])
    d = math.hypot(r["x"] - T[0, 3], r["y"] - T[1, 3])
    return d, math.remainder(r["theta"] - math.atan2(T[1, 0], T[0, 0]), 2 * math.pi)


def test_overhead_nav_parks_over_dds_within_seed_002s_thresholds(tmp_path: Path) -> None:
    from geometry_msgs.msg import Twist
    from std_msgs.msg import String

    from markerservo.ros import qos

    # the overhead camera's extrinsics, as a user of the simulator gets them
    assert main(["sim", "render", "overhead_arena", "--out", str(tmp_path)]) == 0
    extrinsics = tmp_path / "overhead_extrinsics.yaml"
    assert extrinsics.is_file()
    with (
        ros_domain() as env,
        NodeProcess(SIM, ["--ros-args", "-p", "scene:=overhead_arena"], env) as sim,
        NodeProcess(
            "markerservo",
            ["ros", "servo", "overhead-nav", "--ros-args", "-p", f"extrinsics_file:={extrinsics}"],
            env,
        ) as servo,
        TestNode("probe", env) as tn,
    ):
        truth = tn.collect(String, "/sim/truth")
        state = tn.collect(String, "/servo/state")
        cmds = tn.collect(Twist, "/cmd_vel", qos.command_qos())

        def done() -> bool:
            s = json.loads(state.messages[-1].data) if state.messages else {}
            return bool(s.get("done"))

        alive = lambda: sim.alive() and servo.alive()  # noqa: E731
        if not tn.spin_until(done, RUN_DEADLINE, alive=alive):
            last = json.loads(state.messages[-1].data) if state.messages else {}
            logs = "\n".join(p.output()[-2500:] for p in (sim, servo))
            pytest.fail(f"overhead-nav did not finish; last state {last}\n{logs}")
        tn.spin_until(lambda: False, 0.5)  # the closing zero command reaches the robot
        final_state = json.loads(state.messages[-1].data)
        assert final_state["success"], final_state
        final = json.loads(truth.messages[-1].data)
        e_d, e_th = park_errors(final)
        print(f"overhead-nav over DDS: {100 * e_d:.1f} cm, {math.degrees(e_th):.1f} deg")
        assert e_d < POSITION_TOLERANCE_M, (e_d, final)
        assert abs(e_th) < HEADING_TOLERANCE_RAD, (math.degrees(e_th), final)
        assert final["collisions"][final["controlled"]] == 0
        assert sum(1 for c in cmds.messages if c.linear.x != 0.0) > 30  # driven over DDS
        servo.stop()
        assert servo.proc is not None and servo.proc.returncode == 0, servo.output()[-2000:]
