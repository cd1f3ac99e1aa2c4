"""What truly happened in a simulated run: an observer of the servo loop that reads the
world's ground truth (never shown to the behaviour), turns it into metrics and judges the
run: ``success`` in metrics.json is this verdict, not what the behaviour believes.

The behaviour's ``goal()`` says what to judge, each against the seeds' thresholds:
- ``stand_off`` (chase, seed 000): at the end the robot is at rest, its true distance
  error within 5 cm and its true heading error within 10 deg of the marker;
- ``stop_in_view`` (search-and-stop, seed 000 task 2): at the end it stands still with the
  marker truly in the camera's view, and it never stood still for long with none in view;
- ``handover`` (pick-and-follow, seed 001): a box was truly lifted, carried, and left on
  the floor within 0.3 m of the Thymio, which has stopped;
- ``park`` (overhead-nav, seed 002): the base within 5 cm of the target, the heading within
  5 deg of its, no collision.
The figures are the ground-truth ``true_*`` / ``final_*`` metrics; detection rates count
what the behaviour saw.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from markerservo.behaviors.base import Behavior, Goal
from markerservo.loop import LoopStep
from markerservo.messages import Command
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


RELEASE_RADIUS_M = 0.3  # seed 001: the box is put down next to the Thymio
AT_REST_V = 0.01  # m/s: slower than this counts as standing still
AT_REST_W = 0.05  # rad/s
IDLE_GRACE_S = 1.0  # search-and-stop may pause this long with no marker in view


def settle(world: World, max_s: float = 3.0) -> None:
    """Step the world with zero commands until the controlled robot is at rest (at most
    ``max_s``): a run is judged where the robot comes to rest, not mid-deceleration."""
    t_end = world.time + max_s
    while world.time < t_end:
        r = world.truth().robots[world.controlled]
        if abs(r.v) < AT_REST_V and abs(r.vy) < AT_REST_V and abs(r.w) < AT_REST_W:
            return
        world.step(Command.stop())


@dataclass(frozen=True)
class Verdict:
    """The judge's word on a run: ``success`` (None: the goal is not judged) and why."""

    success: bool | None
    why: str


class RunEvaluation:
    """Ground truth of one run, sampled at every loop step (a ``StepObserver``)."""

    wants_frames = False

    def __init__(
        self, world: World, camera: str | None = None, watch_view: bool = True,
        goal_states: Iterable[str] = (),
    ) -> None:  # fmt: skip
        self.world = world
        self.camera = camera or world.primary_camera
        # when the behaviour first reached one of its goal states (the run's time to goal,
        # as the recorder has it, also for runs that write no directory: sweeps)
        self.goal_states = frozenset(goal_states)
        self.goal_reached_s: float | None = None
        # whether to track stand-stills with no marker in view, every step (~0.3 ms: ray
        # tests): only a stop_in_view goal is judged on it
        self.watch_view = watch_view
        r0 = world.truth().robots[world.controlled]
        self.path: list[tuple[float, float]] = [(r0.x, r0.y)]
        self.min_clearance = math.inf
        self.frames = self.detected = self.after_first = self.seen_after = 0
        self.lifted: set[str] = set()  # objects the robots truly held at some step
        self.idle_blind_s = 0.0  # longest true stand-still with no marker in view
        self._idle_since = math.nan

    def markers_in_view(self) -> set[int]:
        """Markers truly in the camera's view now: fully visible (the world's test), or with
        the centre of a face that looks at the camera inside the image (a marker cut by
        the image border by a pixel is in view: the detector is right to see it)."""
        truth = self.world.truth()
        seen = {v.id for v in truth.visible.get(self.camera, [])}
        cam = self.world.cameras[self.camera]
        if cam.T_world_cam is not None:
            T_wc = cam.T_world_cam
        elif cam.robot is not None and cam.T_base_cam is not None:
            r = truth.robots[cam.robot]
            T_wc = se3(rot_z(r.theta), [r.x, r.y, 0.0]) @ cam.T_base_cam
        else:
            return seen
        w, h = cam.model.size
        T_cw = inv(T_wc)
        for mid, T_wm in truth.marker_poses.items():
            T_cm = T_cw @ T_wm
            centre = T_cm[:3, 3]
            if centre[2] <= 0.01 or float(T_cm[:3, 2] @ centre) >= 0:
                continue  # behind the camera, or seen from behind
            u, v = cam.model.project(centre[None, :])[0]
            if 0 <= u <= w - 1 and 0 <= v <= h - 1:
                seen.add(mid)
        return seen

    def on_step(self, step: LoopStep) -> None:
        if self.goal_reached_s is None and step.state in self.goal_states:
            self.goal_reached_s = step.t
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
        self.lifted |= {name for name in truth.held.values() if name}
        if not self.watch_view:
            return
        at_rest = abs(r.v) < AT_REST_V and abs(r.w) < AT_REST_W
        if at_rest and not self.markers_in_view():
            self._idle_since = step.t if math.isnan(self._idle_since) else self._idle_since
            self.idle_blind_s = max(self.idle_blind_s, step.t - self._idle_since)
        else:
            self._idle_since = math.nan

    def close(self) -> None:
        pass

    def goal_errors(self, goal: Goal) -> tuple[float, float]:
        """(distance, heading) errors of the goal on the world as it is now."""
        if goal.kind == "stand_off":
            return stand_off_errors(self.world, goal.marker_id, goal.distance)
        if goal.kind == "park":
            return park_errors(self.world, goal.marker_id)
        return math.nan, math.nan  # nothing to measure (hand-over: see handover_metrics)

    def verdict(self, behavior: Behavior[Any], interrupted: bool = False) -> Verdict:
        """Whether the run truly reached the behaviour's goal (see the module docstring)."""
        if interrupted:
            return Verdict(False, "interrupted before the goal was judged")
        goal = behavior.goal()
        truth = self.world.truth()
        r = truth.robots[self.world.controlled]
        at_rest = abs(r.v) < AT_REST_V and abs(r.vy) < AT_REST_V and abs(r.w) < AT_REST_W
        if goal.kind in ("stand_off", "park"):
            e_d, e_th = self.goal_errors(goal)
            what = "from the stand-off point" if goal.kind == "stand_off" else "from the target"
            if not (math.isfinite(e_d) and math.isfinite(e_th)):
                return Verdict(False, f"no target at the end (marker {goal.marker_id})")
            band = (f"{100 * abs(e_d):.1f} cm {what} (limit {100 * goal.distance_tolerance:g}),"
                    f" heading {math.degrees(abs(e_th)):.1f} deg "
                    f"(limit {math.degrees(goal.heading_tolerance):g})")  # fmt: skip
            if abs(e_d) >= goal.distance_tolerance or abs(e_th) >= goal.heading_tolerance:
                return Verdict(False, "truly " + band)
            if not at_rest:
                return Verdict(False, f"still moving at the end, {band}")
            hits = int(sum(int(n) for n in truth.collisions.values()))
            if goal.kind == "park" and hits:
                return Verdict(False, f"{hits} collision(s), {band}")
            return Verdict(True, "truly " + band)
        if goal.kind == "stop_in_view":
            return self._judge_search(goal, at_rest)
        if goal.kind == "handover":
            return self._judge_handover()
        return Verdict(None, "the behaviour's goal is not judged")

    def _judge_search(self, goal: Goal, at_rest: bool) -> Verdict:
        seen = self.markers_in_view()
        in_view = bool(seen) if goal.marker_id is None else goal.marker_id in seen
        if self.idle_blind_s > IDLE_GRACE_S:
            return Verdict(False, f"stood still {self.idle_blind_s:.1f} s with no marker in view")
        if not at_rest:
            return Verdict(
                False, "still turning at the end" + (" with a marker in view" if in_view else "")
            )
        if not in_view:
            return Verdict(False, "stopped with no marker truly in view")
        return Verdict(True, f"stopped with marker(s) {sorted(seen)} truly in view")

    def _judge_handover(self) -> Verdict:
        h = handover_metrics(self.world)
        box = h.get("box_moved")
        if not self.lifted:
            return Verdict(False, "no box was ever lifted")
        if box is None or h.get("box_held_at_end"):
            return Verdict(False, f"box {box or sorted(self.lifted)[0]} was not put down")
        d = h.get("true_release_distance_m")
        if d is None or not d < RELEASE_RADIUS_M:
            return Verdict(False, f"{box} put down {d:.2f} m from the other robot (limit 0.3)"
                           if d is not None else f"{box} put down with no other robot")  # fmt: skip
        truth = self.world.truth()
        moving = [n for n, r in truth.robots.items()
                  if n != self.world.controlled and (abs(r.v) >= AT_REST_V or abs(r.w) >= AT_REST_W)]  # fmt: skip
        if moving:
            return Verdict(
                False, f"{box} put down {d:.2f} m from {', '.join(moving)}, still moving"
            )
        return Verdict(True, f"{box} lifted, carried and put down {d:.2f} m from the other robot")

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
        if goal.kind == "stop_in_view":
            # where the marker truly is when the robot stopped: its bearing from the robot's
            # heading (the goal's marker, else the nearest of those truly in view)
            seen = self.markers_in_view()
            mid = goal.marker_id if goal.marker_id is not None else (min(seen) if seen else None)
            _, bearing = stand_off_errors(self.world, mid, 0.0)
            out["true_final_bearing_deg"] = _deg(bearing)
        if goal.kind == "park":
            out.update({
                "final_position_error_m": e_d,
                "final_heading_error_deg": _deg(e_th),
                "driven_path_length_m": float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))),
                "min_clearance_m": self.min_clearance if math.isfinite(self.min_clearance) else None,
            })  # fmt: skip
        out.update(handover_metrics(self.world))
        return out
