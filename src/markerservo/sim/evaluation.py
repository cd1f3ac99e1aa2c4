"""What truly happened in a simulated run: an observer of the servo loop that reads the
world's ground truth (never shown to the behaviour) and turns it into metrics.

The behaviour's ``goal()`` says what to judge: a stand-off in front of a marker (chase),
parking on a marker (overhead-nav), a hand-over (pick-and-follow). The figures are the
ground-truth ``true_*`` / ``final_*`` metrics of metrics.json; detection rates count what
the behaviour saw.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from markerservo.behaviors.base import Behavior, Goal
from markerservo.loop import LoopStep
from markerservo.pose import inv, rot_z, se3, wrap_angle, yaw_of
from markerservo.sim.world import Footprint, Truth, World


def _point_to_footprint(x: float, y: float, f: Footprint) -> float:
    """Distance from a point to a footprint's shape (0 inside)."""
    if f.radius > 0:
        return max(0.0, math.hypot(x - f.x, y - f.y) - f.radius)
    c, s = math.cos(f.yaw), math.sin(f.yaw)
    dx, dy = x - f.x, y - f.y
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    return math.hypot(max(abs(lx) - f.hx, 0.0), max(abs(ly) - f.hy, 0.0))


def clearance(truth: Truth, robot: str) -> float:
    """True gap between a circular robot's footprint and the nearest other body (m; < 0
    overlapping, NaN for a rectangular robot)."""
    fp = truth.footprints[robot]
    if fp.radius <= 0:
        return math.nan
    others = [*truth.static, *(f for n, f in truth.footprints.items() if n != robot)]
    if not others:
        return math.inf
    return min(_point_to_footprint(fp.x, fp.y, o) for o in others) - fp.radius


def stand_off_errors(world: World, marker_id: int | None, distance: float) -> tuple[float, float]:
    """Ground-truth chase errors (e_d, e_theta) of the controlled robot to ``marker_id``:
    seed 000 eqs. (2)-(3) in general form, the marker in the true base_link."""
    T_wm = world.truth().marker_poses.get(marker_id) if marker_id is not None else None
    if T_wm is None:
        return math.nan, math.nan
    r = world.truth().robots[world.controlled]
    p = (inv(se3(rot_z(r.theta), [r.x, r.y, 0.0])) @ T_wm)[:3, 3]
    x_r, y_r = float(p[0]), float(p[1])
    return x_r - distance, math.atan2(y_r, x_r)


def park_errors(world: World, marker_id: int | None) -> tuple[float, float]:
    """Ground-truth parking errors: robot base to the marker's floor position (m) and the
    robot's heading to the marker's x axis (rad)."""
    truth = world.truth()
    T_wm = truth.marker_poses.get(marker_id) if marker_id is not None else None
    if T_wm is None:
        return math.nan, math.nan
    r = truth.robots[world.controlled]
    dist = math.hypot(r.x - float(T_wm[0, 3]), r.y - float(T_wm[1, 3]))
    return dist, wrap_angle(r.theta - yaw_of(T_wm))


def handover_metrics(world: World) -> dict[str, Any]:
    """Seed 001's hand-over judged on ground truth: the box that was moved, whether it is
    still held, and how far from the nearest other robot (the Thymio) it was put down."""
    if not world.scene.objects:
        return {}
    truth = world.truth()
    held = {name for name in truth.held.values() if name}
    moved = []
    for spec in world.scene.objects:
        T = truth.object_poses.get(spec.name)
        if T is None:
            continue
        shift = math.hypot(T[0, 3] - spec.center[0], T[1, 3] - spec.center[1])
        if shift > 0.05 or spec.name in held:
            moved.append((spec.name, T))
    if not moved:
        return {"box_moved": None, "box_held_at_end": False, "true_release_distance_m": None}
    name, T = moved[0]
    others = [r for n, r in truth.robots.items() if n != world.controlled]
    dist = min((math.hypot(T[0, 3] - r.x, T[1, 3] - r.y) for r in others), default=math.nan)
    return {
        "box_moved": name,
        "box_held_at_end": name in held,
        "true_release_distance_m": None if name in held or not math.isfinite(dist) else dist,
    }


def _deg(a: float) -> float | None:
    return math.degrees(a) if math.isfinite(a) else None


class RunEvaluation:
    """Ground truth of one run, sampled at every loop step (a ``StepObserver``)."""

    wants_frames = False

    def __init__(self, world: World) -> None:
        self.world = world
        r0 = world.truth().robots[world.controlled]
        self.path: list[tuple[float, float]] = [(r0.x, r0.y)]
        self.min_clearance = math.inf
        self.frames = self.detected = self.after_first = self.seen_after = 0

    def on_step(self, step: LoopStep) -> None:
        if step.image is not None:
            self.frames += 1
            self.detected += step.target_seen
            if step.target_seen or self.after_first:
                self.after_first += 1
                self.seen_after += step.target_seen
        truth = self.world.truth()
        r = truth.robots[self.world.controlled]
        self.path.append((r.x, r.y))
        self.min_clearance = min(self.min_clearance, clearance(truth, self.world.controlled))

    def close(self) -> None:
        pass

    def goal_errors(self, goal: Goal) -> tuple[float, float]:
        """(distance, heading) errors of the goal on the world as it is now."""
        if goal.kind == "stand_off":
            return stand_off_errors(self.world, goal.marker_id, goal.distance)
        if goal.kind == "park":
            return park_errors(self.world, goal.marker_id)
        return math.nan, math.nan  # nothing to measure (hand-over: see handover_metrics)

    def metrics(self, behavior: Behavior[Any]) -> dict[str, Any]:
        """The ground-truth metrics at the end of the run."""
        goal = behavior.goal()
        e_d, e_th = self.goal_errors(goal)
        truth = self.world.truth()
        r = truth.robots[self.world.controlled]
        pts = np.asarray([*self.path, (r.x, r.y)])
        out: dict[str, Any] = {
            "state": behavior.state,
            "true_final_distance_error_m": e_d,
            "true_final_heading_error_deg": _deg(e_th),
            "collisions": int(sum(truth.collisions.values())),
            "camera_frames": self.frames,
            "camera_detection_rate": self.detected / self.frames if self.frames else 0.0,
            # seed 000 question 3: how well the marker is kept in view once found
            "seen_after_first_sight": self.seen_after / self.after_first
            if self.after_first
            else 0.0,
        }
        if goal.kind == "park":
            out.update({
                "final_position_error_m": e_d,
                "final_heading_error_deg": _deg(e_th),
                "driven_path_length_m": float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))),
                "min_clearance_m": self.min_clearance if math.isfinite(self.min_clearance) else None,
            })  # fmt: skip
        out.update(handover_metrics(self.world))
        return out
