"""The benchmarks' closed loop: the simulator driving the same ``ServoLoop`` the runner and
the ROS servo use (built by ``runner.build_loop``), with ground truth sampled every step.
The runner is the user-facing loop with recording; this one only measures, so it keeps
per-step truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from markerservo.behaviors import Behavior
from markerservo.messages import Command
from markerservo.pose import inv, rot_z, se3
from markerservo.runner import GOAL_STATES, build_loop, step_world
from markerservo.sim.evaluation import RunEvaluation, Verdict, settle
from markerservo.sim.world import World
from markerservo.tracking import MarkerTracker

__all__ = ["GOAL_STATES", "Trace", "closed_loop"]


@dataclass
class Trace:
    """Per control step: time, raw detection, what the behaviour saw, state, truth."""

    t: list[float] = field(default_factory=list)
    detected: list[bool] = field(default_factory=list)
    given: list[bool] = field(default_factory=list)  # marker in the behaviour's observation
    state: list[str] = field(default_factory=list)
    x_r: list[float] = field(default_factory=list)  # true marker position in base_link
    y_r: list[float] = field(default_factory=list)
    robot: list[tuple[float, float, float]] = field(default_factory=list)
    marker_xy: list[tuple[float, float]] = field(default_factory=list)
    collisions: int = 0
    verdict: Verdict | None = None  # the ground-truth judge's (sim/evaluation.py)


def closed_loop(
    world: World,
    behavior: Behavior[Any],
    duration: float,
    target_id: int = 0,
    tracker: MarkerTracker | None = None,
    stop_on_done: bool = True,
    settle_s: float | None = None,
) -> Trace:
    """Run until ``duration``, the behaviour is done, or it held a goal state (STOPPED,
    DONE) for ``settle_s`` seconds."""
    loop, name = build_loop(world, behavior, tracker=tracker)
    evaluation = RunEvaluation(world, name, watch_view=behavior.goal().kind == "stop_in_view")
    loop.observers.append(evaluation)
    tr = Trace()
    goal_since = math.nan
    while world.time < duration - 1e-9:
        if stop_on_done and behavior.done:
            break
        if behavior.state in behavior.contract.goal_states:
            goal_since = world.time if math.isnan(goal_since) else goal_since
            if settle_s is not None and world.time - goal_since >= settle_s:
                break
        else:
            goal_since = math.nan
        sim, step = step_world(world, loop, name)
        image = step.image
        raw = step.percept.observation.markers if step.percept is not None else ()
        _sample_truth(world, target_id, tr)
        tr.t.append(sim.time)
        tr.detected.append(
            any(m.id == target_id for m in raw) if image is not None
            else (tr.detected or [False])[-1]
        )  # fmt: skip
        given = any(m.id == target_id for m in step.observation.markers)
        tr.given.append(given or (image is None and bool(tr.given) and tr.given[-1]))
        tr.state.append(behavior.state)
    world.step(Command.stop())
    settle(world)
    tr.collisions = int(sum(world.truth().collisions.values()))
    tr.verdict = evaluation.verdict(behavior)
    return tr


def _sample_truth(world: World, target_id: int, tr: Trace) -> None:
    truth = world.truth()
    r = truth.robots[world.controlled]
    tr.robot.append((r.x, r.y, r.theta))
    T_wm = truth.marker_poses.get(target_id)
    if T_wm is None:
        tr.x_r.append(math.nan)
        tr.y_r.append(math.nan)
        tr.marker_xy.append((math.nan, math.nan))
        return
    p = (inv(se3(rot_z(r.theta), [r.x, r.y, 0.0])) @ T_wm)[:3, 3]
    tr.x_r.append(float(p[0]))
    tr.y_r.append(float(p[1]))
    tr.marker_xy.append((float(T_wm[0, 3]), float(T_wm[1, 3])))
