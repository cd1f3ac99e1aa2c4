"""The RoboMaster EP's gripper as its driver serves it (issue 14): the action ``gripper`` of
type ``robomaster_msgs/action/GripperControl`` (jeguzzi/robomaster_ros).

The test process is the driver's gripper: an action server of that exact type in the
robot's namespace. It forwards each goal to the simulated gripper, the only way the box
can move: the servo's String topic is pointed elsewhere. So pick-and-follow succeeds on
ground truth only if the goals arrive, and at the right moments: OPEN at the start, CLOSE
at the box (GRASP), OPEN behind the Thymio (RELEASE).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest

from markerservo.sim.evaluation import RELEASE_RADIUS_M
from tests.ros.test_presets import ROBOMASTER_CAMERA
from tests.ros.test_sim_node import SIM, _fail, _state
from tests.ros_helpers import NodeProcess, TestNode, requires_ros, ros_domain

NS = "/rm1"
DEADLINE = 120.0  # s wall: the scene's hand-over takes ~36 s of simulated time
MARKER_SIZES = "55-57=0.05,74=0.08"  # the scene's: 5 cm on the boxes, 8 cm on the Thymio
BOX_MARKERS = {"box_55": "55", "box_56": "56", "box_57": "57"}


class GripperDriver:
    """The driver's action server: records each goal with what was true when it came."""

    def __init__(self, tn: TestNode, truth: Any, state: Any) -> None:
        from rclpy.action import ActionServer
        from robomaster_msgs.action import GripperControl
        from std_msgs.msg import String

        self.goals: list[dict[str, Any]] = []
        self._truth, self._state, self._type = truth, state, GripperControl
        self._to_sim = tn.publisher(String, f"{NS}/gripper_command")
        self._string = String
        self.server = ActionServer(tn.node, GripperControl, f"{NS}/gripper", self._execute)

    def _execute(self, handle: Any) -> Any:
        goal = handle.request
        names = {goal.OPEN: "open", goal.CLOSE: "close", goal.PAUSE: "pause"}
        last = json.loads(self._truth.messages[-1].data) if self._truth.messages else {}
        self.goals.append({"target": names.get(goal.target_state, goal.target_state),
                           "power": goal.power, "servo": _state(self._state.messages).get("state"),
                           "n_states": len(self._state.messages),
                           "held": last.get("held", {}).get("robomaster")})  # fmt: skip
        if goal.target_state in (goal.OPEN, goal.CLOSE):
            self._to_sim.publish(self._string(data=names[goal.target_state]))
        handle.succeed()
        result = self._type.Result()
        return result


def _box_to_thymio(truth: dict[str, Any], box: str) -> float:
    T_wm = np.array(truth["markers"][BOX_MARKERS[box]])
    t = truth["robots"]["thymio"]
    return math.hypot(T_wm[0, 3] - t["x"], T_wm[1, 3] - t["y"])


@pytest.mark.ros
@pytest.mark.slow
@requires_ros
def test_pick_and_follow_drives_the_robomaster_gripper_action() -> None:
    from std_msgs.msg import String

    with (
        ros_domain() as env,
        NodeProcess(SIM, ["--ros-args", "-p", "scene:=robomaster_pick", "-r", f"__ns:={NS}",
                          "-r", f"camera/image_raw:={ROBOMASTER_CAMERA[0]}"], env) as sim,
        NodeProcess("markerservo", ["ros", "servo", "pick-and-follow", "--robot", "robomaster_ep",
                                    "--ros-args", "-r", f"__ns:={NS}",
                                    "-p", f"marker_sizes:={MARKER_SIZES}",
                                    "-p", "gripper_topic:=gripper_string_not_read",
                                    # the whole suite beside it can slow the sim's renders
                                    # until frames arrive 0.33 s old (one fresh-clone run):
                                    # this test is the gripper action; staleness has its own
                                    "-p", "max_image_age:=0.6"],
                    env) as servo,
        TestNode("robomaster_gripper", env) as tn,
    ):  # fmt: skip
        truth = tn.collect(String, f"{NS}/sim/truth")
        state = tn.collect(String, f"{NS}/servo/state")
        driver = GripperDriver(tn, truth, state)
        alive = lambda: sim.alive() and servo.alive()  # noqa: E731
        done = lambda: _state(state.messages).get("state") in ("DONE", "FAILED")  # noqa: E731
        if not tn.spin_until(done, DEADLINE, alive=alive):
            _fail(f"no end; last {_state(state.messages)}; goals {driver.goals}", sim, servo)
        tn.spin_until(lambda: False, 1.0)  # the last truth after the release
        out = servo.output()

    final = _state(state.messages)
    states = [json.loads(m.data)["state"] for m in state.messages]
    path = [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]]
    assert final["success"], f"{final}\n{path}\n{driver.goals}\n{out[-3000:]}"
    assert [g["target"] for g in driver.goals] == ["open", "close", "open"], driver.goals
    opened, close, release = driver.goals
    assert opened["servo"] in ("ALIGN", None) and opened["held"] is None  # from the start
    # closed at the box: in GRASP, or at the step that enters it (the goal and the state
    # message of that step travel separately, so either may arrive first)
    n = close["n_states"]
    after = states[n] if n < len(states) else None
    assert close["servo"] == "GRASP" or (close["servo"], after) == ("APPROACH", "GRASP"), close
    assert close["held"] is None
    assert release["servo"] == "RELEASE" and release["held"] in BOX_MARKERS  # carried
    assert all(g["power"] == pytest.approx(0.5) for g in driver.goals)  # the driver's default
    end = json.loads(truth.messages[-1].data)
    assert end["held"]["robomaster"] is None  # put down ...
    box = release["held"]
    assert _box_to_thymio(end, box) < RELEASE_RADIUS_M + 0.05  # ... beside the Thymio
    assert "gripper: action /rm1/gripper (robomaster_msgs/action/GripperControl)" in out
