"""A minimal closed loop for the benchmarks: sim -> perception -> (tracker) -> behaviour ->
limits, with ground truth sampled every step. The runner (``markerservo.runner``) is the
user-facing loop with recording; this one only measures, so it keeps per-step truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from markerservo.behaviors import Behavior
from markerservo.control.limits import Limiter, limits_for
from markerservo.markers import Detector
from markerservo.messages import Command, Observation
from markerservo.perception import Perception
from markerservo.pose import MarkerSizes, inv, rot_z, se3
from markerservo.sim.world import World
from markerservo.tracking import MarkerTracker

GOAL_STATES = frozenset({"STOPPED", "DONE"})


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


def perception_for(world: World) -> Perception:
    cam = world.cameras[world.primary_camera]
    markers = world.scene.markers
    sizes = MarkerSizes(markers[0].size if markers else 0.1, {m.id: m.size for m in markers})
    dicts = sorted({m.dictionary for m in markers}) or ["DICT_5X5_250"]
    assert cam.T_base_cam is not None
    return Perception(cam.model, Detector(dicts), sizes, np.asarray(cam.T_base_cam))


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
    perception = perception_for(world)
    name = world.primary_camera
    limiter = Limiter(limits_for(world.robot(world.controlled).spec.type))
    cmd = Command.stop()
    tr = Trace()
    goal_since = math.nan
    while world.time < duration - 1e-9:
        if stop_on_done and behavior.done:
            break
        if behavior.state in GOAL_STATES:
            goal_since = world.time if math.isnan(goal_since) else goal_since
            if settle_s is not None and world.time - goal_since >= settle_s:
                break
        else:
            goal_since = math.nan
        sim = world.step(cmd)
        image = sim.images.get(name)
        if image is not None:
            obs = perception.perceive(image, sim.stamps.get(name, sim.time), sim.odometry)
            o = obs.observation
        else:
            o = Observation(sim.time, (), sim.odometry, perception.camera,
                            perception.T_base_cam, image_seen=False)  # fmt: skip
        raw_seen = any(m.id == target_id for m in o.markers)
        if tracker is not None:
            o = tracker.update(o)
        o = Observation(sim.time, o.markers, o.odometry, o.camera, o.T_base_cam, o.image_seen)
        cmd = limiter.apply(behavior.step(o), world.dt)
        truth = world.truth()
        r = truth.robots[world.controlled]
        T_wm = truth.marker_poses.get(target_id)
        if T_wm is not None:
            p = (inv(se3(rot_z(r.theta), [r.x, r.y, 0.0])) @ T_wm)[:3, 3]
            tr.x_r.append(float(p[0]))
            tr.y_r.append(float(p[1]))
            tr.marker_xy.append((float(T_wm[0, 3]), float(T_wm[1, 3])))
        else:
            tr.x_r.append(math.nan)
            tr.y_r.append(math.nan)
            tr.marker_xy.append((math.nan, math.nan))
        tr.t.append(sim.time)
        tr.detected.append(raw_seen if image is not None else (tr.detected or [False])[-1])
        tr.given.append(any(m.id == target_id for m in o.markers) or (
            not o.image_seen and bool(tr.given) and tr.given[-1]))  # fmt: skip
        tr.state.append(behavior.state)
        tr.robot.append((r.x, r.y, r.theta))
    world.step(Command.stop())
    tr.collisions = int(sum(world.truth().collisions.values()))
    return tr
