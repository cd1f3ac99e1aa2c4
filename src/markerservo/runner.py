"""Closed loop in the simulator: world -> rendered image -> perception -> behaviour -> limits.

This is a shell around the pure core (DESIGN.md): it owns the clock, the recorder and
Ctrl-C. The behaviour sees only what a robot would (images, odometry), never ground truth;
ground truth goes to the recorder for the top-view plot and the ``true_*`` metrics.

Two kinds of behaviour camera. Onboard (the default): the primary camera rides on the
robot and the behaviour gets marker poses in base_link. Fixed (a behaviour with
``camera_mount = "fixed"``, e.g. ``overhead-nav``): the scene's fixed camera (the primary
one if it is fixed); the behaviour gets its calibration once at set-up through
``set_camera(model, T_world_cam)`` -- read from the scene's camera spec as a user reads a
calibration file -- and the frame itself in ``Observation.image`` when it sets
``needs_image``. Either way the controlled robot is driven by ``world.step(cmd)``.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from markerservo.behaviors import Behavior, make_behavior
from markerservo.camera import CameraModel
from markerservo.control.limits import Limiter, RobotLimits, limits_for
from markerservo.errors import MarkerServoError
from markerservo.markers import Detector, check_backend
from markerservo.messages import Command, Observation, Odometry
from markerservo.perception import Perception
from markerservo.pose import MarkerSizes, inv, rot_z, se3, wrap_angle, yaw_of
from markerservo.report.overlay import annotate
from markerservo.report.recorder import RunRecorder
from markerservo.sim.world import Footprint, Truth, World
from markerservo.tracking import MarkerTracker

# The seed-000 stop thresholds the true final errors are judged against.
DISTANCE_TOLERANCE_M = 0.05
HEADING_TOLERANCE_RAD = math.radians(10.0)


@dataclass
class RunConfig:
    """One simulated run: which behaviour, where, how long, and where the report goes."""

    behavior: str = "chase"
    scene: str = "chase"
    seed: int = 0
    duration: float = 60.0
    out_dir: Path | None = Path("runs/latest")
    video: bool = True
    realtime: bool = False
    params: dict[str, Any] = field(default_factory=dict)
    scene_overrides: dict[str, Any] | None = None
    # End the run once the behaviour has held a goal state this long (None: run the full
    # duration, e.g. to watch a moving marker being followed).
    settle_s: float | None = 2.0
    tracker: bool = False  # smooth poses, reject ID glitches and flips (markerservo.tracking)
    backend: str = "auto"  # detection back end: auto | opencv | apriltag3 (markers.Detector)
    view: bool = False  # live window (needs a display)
    record: Path | None = None  # also write images, poses and commands as ROS 2 MCAP


class _Taps:
    """The optional outputs beside the recorder: the live window and the MCAP recording."""

    def __init__(self, config: RunConfig, title: str, camera: str) -> None:
        self.camera = camera
        self.live: Any = None
        self.mcap: Any = None
        if config.view:
            from markerservo.report.live import LiveView

            self.live = LiveView(title)
        if config.record is not None:
            from markerservo.ros.record import McapRecorder

            self.mcap = McapRecorder(config.record)

    @property
    def wants_frames(self) -> bool:
        return self.live is not None or self.mcap is not None

    def step(self, t: float, image: NDArray[Any] | None, annotated: NDArray[Any] | None,
             poses: list[NDArray[Any]], cmd: Command, state: str,
             telemetry: Mapping[str, float]) -> None:  # fmt: skip
        if self.live is not None:
            self.live.update(
                t, annotated, telemetry.get("distance_error_m", math.nan),
                telemetry.get("heading_error_rad", math.nan), state,
            )  # fmt: skip
        if self.mcap is not None:
            frame = f"{self.camera}_optical_frame"
            if image is not None:
                self.mcap.image(t, f"/{self.camera}/image_raw", image, frame)
                self.mcap.poses(t, "/markers/poses", frame, poses)
            self.mcap.twist(t, "/cmd_vel", cmd)
            self.mcap.string(t, "/servo/state", json.dumps({"state": state, **telemetry}))

    def close(self) -> None:
        if self.live is not None:
            self.live.close()
        if self.mcap is not None:
            self.mcap.close()


GOAL_STATES = frozenset({"STOPPED", "DONE"})


@dataclass
class RunResult:
    metrics: dict[str, Any]
    out_dir: Path | None
    interrupted: bool = False


ProgressFn = Callable[[float, str], None]


def _perception_for(world: World, camera: str, backend: str = "auto") -> Perception:
    """The robot's perception: its camera and the marker sizes the user printed."""
    cam = world.cameras[camera]
    if cam.T_base_cam is None:
        raise MarkerServoError(f"camera {camera!r} is not on the robot; pick an onboard camera")
    detector, sizes = _detector_for(world, backend)
    return Perception(cam.model, detector, sizes, np.asarray(cam.T_base_cam))


def _detector_for(world: World, backend: str = "auto") -> tuple[Detector, MarkerSizes]:
    markers = world.scene.markers
    dictionaries = sorted({m.dictionary for m in markers}) or ["DICT_5X5_250"]
    sizes = MarkerSizes(
        default=markers[0].size if markers else 0.1, by_id={m.id: m.size for m in markers}
    )
    return Detector(dictionaries, backend=check_backend(backend)), sizes


def _behavior_camera(world: World, bhv: Behavior[Any]) -> str:
    """The camera the behaviour sees through: the primary camera, or for a behaviour with a
    fixed camera the primary one if it is fixed, else the scene's first fixed camera."""
    if getattr(bhv, "camera_mount", "onboard") != "fixed":
        return world.primary_camera
    if world.cameras[world.primary_camera].T_world_cam is not None:
        return world.primary_camera
    fixed = [n for n, c in world.cameras.items() if c.T_world_cam is not None]
    if not fixed:
        raise MarkerServoError(
            f"behaviour {bhv.name!r} needs a fixed camera (e.g. an overhead one) and scene "
            f"{world.scene.name!r} has none; use a scene like overhead_arena"
        )
    return fixed[0]


def _calibration(world: World, camera: str) -> tuple[CameraModel, NDArray[np.float64]]:
    """A fixed camera's (model, T_world_cam) as the scene file states them: what a user
    has in their calibration file, not a per-step truth."""
    spec = next(c for c in world.scene.cameras if c.name == camera)
    return spec.model, np.asarray(spec.pose, dtype=np.float64).copy()


def _point_to_footprint(x: float, y: float, f: Footprint) -> float:
    """Distance from a point to a footprint's shape (0 inside)."""
    if f.radius > 0:
        return max(0.0, math.hypot(x - f.x, y - f.y) - f.radius)
    c, s = math.cos(f.yaw), math.sin(f.yaw)
    dx, dy = x - f.x, y - f.y
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    return math.hypot(max(abs(lx) - f.hx, 0.0), max(abs(ly) - f.hy, 0.0))


def _clearance(truth: Truth, robot: str) -> float:
    """True gap between a circular robot's footprint and the nearest other body (m; < 0
    overlapping, NaN for a rectangular robot)."""
    fp = truth.footprints[robot]
    if fp.radius <= 0:
        return math.nan
    others = [*truth.static, *(f for n, f in truth.footprints.items() if n != robot)]
    if not others:
        return math.inf
    return min(_point_to_footprint(fp.x, fp.y, o) for o in others) - fp.radius


def _target_errors(world: World, target_id: int | None) -> tuple[float, float]:
    """Ground-truth parking errors: robot base to the target marker's floor position (m)
    and robot heading to the marker's x axis (rad)."""
    truth = world.truth()
    T_wm = truth.marker_poses.get(target_id) if target_id is not None else None
    if T_wm is None:
        return math.nan, math.nan
    r = truth.robots[world.controlled]
    dist = math.hypot(r.x - float(T_wm[0, 3]), r.y - float(T_wm[1, 3]))
    return dist, wrap_angle(r.theta - yaw_of(T_wm))


def _handover_metrics(world: World) -> dict[str, Any]:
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


def _true_errors(world: World, target_id: int | None, d_desired: float) -> tuple[float, float]:
    """Ground-truth chase errors (e_d, e_theta) of the controlled robot to ``target_id``."""
    if target_id is None:
        return math.nan, math.nan
    truth = world.truth()
    T_wm = truth.marker_poses.get(target_id)
    if T_wm is None:
        return math.nan, math.nan
    r = truth.robots[world.controlled]
    # Same frame as the law: the marker in base_link (seed 000 eqs. (2)-(3) in general form).
    T_wb = se3(rot_z(r.theta), [r.x, r.y, 0.0])
    p = (inv(T_wb) @ T_wm)[:3, 3]
    x_r, y_r = float(p[0]), float(p[1])
    return x_r - d_desired, math.atan2(y_r, x_r)


def odom_in_world(start: tuple[float, float, float], odom: Odometry) -> tuple[float, float, float]:
    """An odometry pose drawn in the world frame (odometry starts at the start pose)."""
    x0, y0, th0 = start
    c, s = math.cos(th0), math.sin(th0)
    return (x0 + c * odom.x - s * odom.y, y0 + s * odom.x + c * odom.y, th0 + odom.theta)


def _limits_dict(lim: RobotLimits) -> dict[str, float]:
    # v_min = 0: the chase law never reverses (seed 000), shown on commands.png
    return {"v_max": lim.v_max, "vy_max": lim.vy_max, "w_max": lim.w_max}


def _geometry(world: World, rec: RunRecorder) -> None:
    markers = []
    for mid, T in world.marker_poses().items():
        # the printed face looks along the marker's +z axis
        n = T[:3, 2]
        markers.append((mid, float(T[0, 3]), float(T[1, 3]), math.atan2(n[1], n[0])))
    obstacles = []
    for b in [*world.scene.obstacles, *world.scene.objects]:
        c, s = math.cos(b.yaw), math.sin(b.yaw)
        hx, hy = b.size[0] / 2, b.size[1] / 2
        obstacles.append([
            (b.center[0] + c * u - s * v, b.center[1] + s * u + c * v)
            for u, v in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))
        ])  # fmt: skip
    rec.set_scene_geometry(markers=markers, obstacles=obstacles)


def run(
    config: RunConfig,
    progress: ProgressFn | None = None,
    behavior: Behavior[Any] | None = None,
    world: World | None = None,
) -> RunResult:
    """Run one behaviour in the simulator until it ends or ``duration`` runs out.

    Ctrl-C stops the robot and still writes a complete run directory (then re-raises
    nothing: the result says ``interrupted``).
    """
    if not (math.isfinite(config.duration) and config.duration > 0):
        raise MarkerServoError(
            f"duration must be a positive number of seconds, got {config.duration}"
        )
    world = world or World.from_scene(
        config.scene, seed=config.seed, realtime=config.realtime, overrides=config.scene_overrides
    )
    bhv = behavior or make_behavior(config.behavior, **config.params)
    camera_name = _behavior_camera(world, bhv)
    fixed = world.cameras[camera_name].T_world_cam is not None
    if fixed:
        model, T_world_cam = _calibration(world, camera_name)
        set_camera = getattr(bhv, "set_camera", None)
        if callable(set_camera):
            set_camera(model, T_world_cam)
        # Fixed camera: marker poses in base_link mean nothing; detections are only drawn.
        detector, sizes = _detector_for(world, config.backend)
        perception = Perception(model, detector, sizes, np.eye(4))
    else:
        perception = _perception_for(world, camera_name, config.backend)
    needs_image = bool(getattr(bhv, "needs_image", False))
    robot_type = world.robot(world.controlled).spec.type
    limiter = Limiter(limits_for(robot_type))
    d_desired = float(getattr(bhv.params, "d_desired", 0.0) or 0.0)
    tracker = MarkerTracker() if config.tracker and not fixed else None
    # before the recorder: a window that cannot open must not leave a half run directory
    taps = _Taps(config, f"markerservo {bhv.name} in {config.scene}", camera_name)
    rec = None
    if config.out_dir is not None:
        rec = RunRecorder(
            config.out_dir,
            behavior=bhv.name,
            scene=str(config.scene),
            seed=config.seed,
            fps=1.0 / world.dt,
            video=config.video,
            limits=_limits_dict(limiter.limits),
            state_events=False,
            distance_tolerance_m=getattr(bhv, "goal_distance_tolerance_m", DISTANCE_TOLERANCE_M),
            heading_tolerance_rad=getattr(bhv, "goal_heading_tolerance_rad", HEADING_TOLERANCE_RAD),
        )
        _geometry(world, rec)
    r0 = world.truth().robots[world.controlled]
    start = (r0.x, r0.y, r0.theta)  # the odometry frame is the robot's start pose
    cmd = Command.stop()
    interrupted = False
    wall0 = time.monotonic()
    frames = detected = after_first = seen_after = 0
    goal_since = math.nan
    truth_path = [(r0.x, r0.y)]
    min_clearance = math.inf
    try:
        while world.time < config.duration - 1e-9 and not bhv.done:
            if bhv.state in GOAL_STATES:
                goal_since = world.time if math.isnan(goal_since) else goal_since
                if config.settle_s is not None and world.time - goal_since >= config.settle_s:
                    break
            else:
                goal_since = math.nan
            sim = world.step(cmd)
            image = sim.images.get(camera_name)
            percept = None
            drawn = (rec is not None and config.video) or taps.wants_frames
            if image is not None and (not fixed or drawn):
                percept = perception.perceive(
                    image, sim.stamps.get(camera_name, sim.time), sim.odometry
                )
            if percept is not None and not fixed:
                obs = percept.observation
                if tracker is not None:
                    obs = tracker.update(obs)
            else:
                obs = Observation(
                    t=sim.time, odometry=sim.odometry, camera=perception.camera,
                    T_base_cam=perception.T_base_cam, image_seen=image is not None,
                )  # fmt: skip
            raw = bhv.step(Observation(
                t=sim.time, markers=obs.markers, odometry=obs.odometry, camera=obs.camera,
                T_base_cam=obs.T_base_cam, image_seen=obs.image_seen,
                image=image if needs_image else None,
            ))  # fmt: skip
            cmd = limiter.apply(raw, world.dt)
            tel = bhv.telemetry()
            # what the behaviour saw: a fixed camera's behaviour reports its robot's marker
            seen = tel.get("robot_visible", math.nan) > 0 if fixed else bool(obs.markers)
            if image is not None:
                frames += 1
                detected += seen
                if seen or after_first:
                    after_first += 1
                    seen_after += seen
            if fixed:
                truth = world.truth()
                r = truth.robots[world.controlled]
                truth_path.append((r.x, r.y))
                min_clearance = min(min_clearance, _clearance(truth, world.controlled))
            if rec is not None:
                for tr in bhv.pop_events():
                    rec.event(tr.t, "state", **tr.to_dict())
                r = world.truth().robots[world.controlled]
                odo = odom_in_world(start, sim.odometry)
                rec.sample(
                    sim.time, state=bhv.state, command=cmd, telemetry=tel,
                    detected=seen, robot_pose=(r.x, r.y, r.theta),
                    odometry_pose=odo,
                )  # fmt: skip
            annotated = None
            if percept is not None and image is not None and drawn:
                tid = tel.get("target_id", math.nan)
                overlay = getattr(bhv, "draw_overlay", None)
                frame = overlay(image) if callable(overlay) else image
                annotated = annotate(
                    frame, percept.detections, percept.poses, perception.camera,
                    state=bhv.state, command=cmd, telemetry=tel, t=sim.time,
                    highlight=int(tid) if math.isfinite(tid) else None,
                )  # fmt: skip
                if rec is not None and config.video:
                    rec.frame(sim.time, annotated)
            if taps.wants_frames:
                poses = [p.T_cam_marker for p in percept.poses] if percept is not None else []
                taps.step(sim.time, image, annotated, poses, cmd, bhv.state, tel)
            if progress is not None:
                progress(sim.time, bhv.state)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        # The robot is never left moving: one zero command closes every run. It carries the
        # behaviour's last gripper request (a behaviour that ends by opening its gripper).
        world.step(Command.stop(cmd.gripper))
        taps.close()
    tel = bhv.telemetry()
    tid = tel.get("target_id", math.nan)
    if fixed:
        # Parking on a target (seed 002): the robot base onto the target marker, its heading.
        p_tid = getattr(bhv.params, "target_id", None)
        e_d, e_th = _target_errors(world, p_tid if isinstance(p_tid, int) else None)
    elif hasattr(bhv.params, "d_desired"):
        e_d, e_th = _true_errors(world, int(tid) if math.isfinite(tid) else None, d_desired)
    else:  # no stand-off distance to judge (pick-and-follow: see the hand-over metrics)
        e_d, e_th = math.nan, math.nan
    extra: dict[str, Any] = {
        "state": bhv.state,
        "true_final_distance_error_m": e_d,
        "true_final_heading_error_deg": math.degrees(e_th) if math.isfinite(e_th) else None,
        "collisions": int(sum(world.truth().collisions.values())),
        "real_time_factor": world.time / max(time.monotonic() - wall0, 1e-9),
        "camera_frames": frames,
        "camera_detection_rate": detected / frames if frames else 0.0,
        # seed 000 question 3: how well the marker is kept in view once found
        "seen_after_first_sight": seen_after / after_first if after_first else 0.0,
    }
    if fixed:
        truth_path.append((world.truth().robots[world.controlled].x,
                           world.truth().robots[world.controlled].y))  # fmt: skip
        pts = np.asarray(truth_path)
        extra.update({
            "final_position_error_m": e_d,
            "final_heading_error_deg": math.degrees(e_th) if math.isfinite(e_th) else None,
            "driven_path_length_m": float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))),
            "min_clearance_m": min_clearance if math.isfinite(min_clearance) else None,
        })  # fmt: skip
    extra.update(_handover_metrics(world))
    run_metrics = getattr(bhv, "run_metrics", None)
    if callable(run_metrics):
        extra.update(run_metrics())
    if rec is not None:
        map_image = getattr(bhv, "map_image", None)
        img = map_image() if callable(map_image) else None
        if img is not None:
            rec.add_image("map.png", img)
        planned = getattr(bhv, "first_path", None)
        if fixed and getattr(bhv, "has_extrinsics", False) and planned is not None:
            rec.set_planned_path(planned)  # the floor frame is the world's
    at_goal = bhv.state in GOAL_STATES
    success = (bool(bhv.success) or (not bhv.done and at_goal)) and not interrupted
    if interrupted:
        reason = f"interrupted by user at {world.time:.1f} s in state {bhv.state}"
    elif bhv.reason:
        reason = bhv.reason
    elif at_goal:
        reason = f"holding {bhv.state} at {world.time:.1f} s"
    else:
        reason = f"time limit of {config.duration:g} s reached in state {bhv.state}"
    if rec is not None:
        metrics = rec.close(
            success=success, reason=reason, extra_metrics=extra, interrupted=interrupted
        )
    else:
        metrics = {
            "behavior": bhv.name,
            "success": success,
            "reason": reason,
            "sim_time_s": world.time,
            **extra,
        }
    return RunResult(metrics, config.out_dir, interrupted)


def summarize_params(params: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in params.items()) or "defaults"
