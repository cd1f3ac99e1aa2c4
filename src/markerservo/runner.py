"""Closed loop in the simulator: the world renders, ``ServoLoop`` steps, the world moves.

A shell around the pure core (docs/design.md): it owns the clock, the run directory and
Ctrl-C. The behaviour sees only what a robot would (images, odometry), never ground truth;
ground truth goes to the observers that report it (the top view, ``RunEvaluation``'s
``true_*`` metrics). What the behaviour needs (an onboard or a fixed camera, the frame
itself, its goal states) comes from its declared ``contract``, never from probing it. A
fixed camera's calibration and pose are read from the scene's camera spec, as a user reads
a calibration file.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from markerservo import signals
from markerservo.behaviors import Behavior, make_behavior
from markerservo.behaviors.base import (
    SEED_DISTANCE_TOLERANCE_M,
    SEED_HEADING_TOLERANCE_RAD,
    Goal,
    param_specs,
)
from markerservo.control.limits import Limiter, RobotLimits, limits_for
from markerservo.errors import Interrupted, MarkerServoError, OutputError
from markerservo.loop import LoopStep, ServoLoop
from markerservo.markers import Detector, check_backend
from markerservo.messages import Command, Odometry
from markerservo.pose import MarkerSizes
from markerservo.sim.evaluation import (
    RELEASE_RADIUS_M,
    RunEvaluation,
    park_errors,
    settle,
    stand_off_errors,
)
from markerservo.sim.sensing import profile_for
from markerservo.sim.world import SimObservation, Truth, World
from markerservo.tracking import MarkerTracker

if TYPE_CHECKING:  # imported where used: a run without a report needs no matplotlib or av
    from markerservo.report.recorder import RunRecorder

# The seed-000 stop thresholds the true final errors are judged against.
DISTANCE_TOLERANCE_M = SEED_DISTANCE_TOLERANCE_M
HEADING_TOLERANCE_RAD = SEED_HEADING_TOLERANCE_RAD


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
    # the behaviour's camera model from markerservo calibrate on chessboard views rendered
    # through the camera (sim.calibration_views), instead of the scene file's
    calibrate: bool = False
    # sensing profile (sim.sensing): realistic | ideal; None: realistic for a built-in
    # scene, ideal (the file as written) for a scene file
    profile: str | None = None
    view: bool = False  # live window (needs a display)
    record: Path | None = None  # also write images, poses and commands as ROS 2 MCAP


GOAL_STATES = frozenset({"STOPPED", "DONE"})  # the default goal states of a behaviour


@dataclass
class RunResult:
    metrics: dict[str, Any]
    out_dir: Path | None
    interrupted: bool = False


ProgressFn = Callable[[float, str], None]


def _detector_for(world: World, backend: str = "auto") -> tuple[Detector, MarkerSizes]:
    """The detector and the marker sizes the user printed (as they believe them)."""
    dictionaries = sorted({m.dictionary for m in world.scene.markers}) or ["DICT_5X5_250"]
    return Detector(dictionaries, backend=check_backend(backend)), world.belief.sizes


def _behavior_camera(world: World, bhv: Behavior[Any]) -> str:
    """The camera the behaviour sees through: the primary camera, or for a behaviour with a
    fixed camera the primary one if it is fixed, else the scene's first fixed camera."""
    if bhv.contract.camera != "fixed":
        cam = world.cameras[world.primary_camera]
        if cam.T_base_cam is None:
            raise MarkerServoError(
                f"camera {world.primary_camera!r} is not on the robot; pick an onboard camera"
            )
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


def build_loop(
    world: World,
    bhv: Behavior[Any],
    backend: str = "auto",
    tracker: MarkerTracker | None = None,
    calibrate: bool = False,
) -> tuple[ServoLoop, str]:
    """The servo loop for ``bhv`` in ``world`` and the name of the camera it uses.

    The calibration is the world's ``belief`` (what a user has in their calibration file
    and measured, ``sim.sensing``), not a per-step truth: an onboard camera's model and
    mount, or a fixed camera's model and pose in the world. With ``calibrate`` (the ideal
    profile) the camera model is the one ``markerservo calibrate`` estimates from
    chessboard views rendered through the camera.
    """
    name = _behavior_camera(world, bhv)
    detector, sizes = _detector_for(world, backend)
    limiter = Limiter(limits_for(world.robot(world.controlled).spec.type))
    belief = world.belief
    model = belief.models[name]
    if calibrate and world.sensing.profile == "ideal":
        from markerservo.sim.calibration_views import calibrated_model

        model = calibrated_model(model)
    pose = np.asarray(belief.poses[name], dtype=np.float64).copy()
    if bhv.contract.camera == "fixed":
        loop = ServoLoop.for_behavior(bhv, model, detector, sizes, limiter, T_world_cam=pose)
    else:
        loop = ServoLoop.for_behavior(
            bhv, model, detector, sizes, limiter, T_base_cam=pose, tracker=tracker
        )
    return loop, name


class _Frames:
    """The annotated frame of a step, drawn once for every observer that shows it."""

    def __init__(self, behavior: Behavior[Any]) -> None:
        self.behavior = behavior
        self.onboard = behavior.contract.camera != "fixed"
        # the step drawn last, held (an id alone could be a new step's at the same address)
        self._step: LoopStep | None = None
        self._img: NDArray[np.uint8] | None = None

    def of(self, step: LoopStep) -> NDArray[np.uint8] | None:
        if self._step is not step:
            job = self.job(step)
            self._img = None if job is None else job()
            self._step = step
        return self._img

    def job(self, step: LoopStep) -> Callable[[], NDArray[np.uint8]] | None:
        """The step's annotated frame as a call that draws it later, on another thread
        (the recorder's video worker): the behaviour's own drawing is made now (its state
        moves on); the frame is the world's own, never reused or changed after it was
        delivered (``World.step``), and ``annotate`` draws on a copy; the rest is
        immutable."""
        if step.image is None or step.percept is None:
            return None
        if self._step is step and self._img is not None:
            img = self._img
            return lambda: img
        from markerservo.report.overlay import annotate

        tid = step.telemetry.get("target_id", math.nan)
        goal = self.behavior.goal()
        base = self.behavior.draw_overlay(step.image)
        # an onboard camera's markers are labelled in base_link (x_R, as e_d is); a fixed
        # camera's by their distance from it
        return partial(
            annotate, base, step.percept.detections, step.percept.poses, step.camera,
            state=step.state, command=step.command, telemetry=dict(step.telemetry), t=step.t,
            highlight=int(tid) if math.isfinite(tid) else None,
            markers=step.observation.markers if self.onboard else None,
            d_desired=goal.distance if goal.kind == "stand_off" else None,
        )  # fmt: skip


# The run video keeps every n-th camera frame (its frame rate says so: 15 fps for a 30 fps
# camera). Overlay and x264 cost ~4 ms a kept frame on the video thread; at every frame that
# thread, not the loop, would set the pace of a fast run (benchmarks/bench_video.py).
VIDEO_EVERY = 2


class _Recording:
    """The run directory (``RunRecorder``): events, samples with true and odometry poses,
    the goal's true errors and the true paths of what else moves, and the annotated video.
    Ground truth is read here, for the report, never handed to the behaviour."""

    def __init__(
        self, rec: RunRecorder, world: World, frames: _Frames, video: bool,
        evaluation: RunEvaluation, camera: str,
    ) -> None:  # fmt: skip
        self.rec = rec
        self.world = world
        self.frames = frames
        self.wants_frames = video
        self.evaluation = evaluation
        r0 = world.truth().robots[world.controlled]
        self.start = (r0.x, r0.y, r0.theta)  # the odometry frame is the robot's start pose
        self.gripper: str | None = None  # the last request sent: it holds until the next
        self.marker: int | None = None  # the goal's last named marker, kept while it is lost
        self.camera_frames = 0
        # the world renders in colour just the frames the video keeps (``World.set_color``
        # with ``every``), unless something else shows every frame
        self.colour_marks_kept = world.cameras[camera].color_every > 1

    def on_step(self, step: LoopStep) -> None:
        for tr in step.events:
            self.rec.event(tr.t, "state", **tr.to_dict())
        truth = self.world.truth()
        r = truth.robots[self.world.controlled]
        odo = step.observation.odometry
        self.gripper = step.command.gripper or self.gripper
        self.rec.sample(
            step.t, state=step.state, command=step.command, telemetry=step.telemetry,
            detected=step.target_seen, robot_pose=(r.x, r.y, r.theta),
            odometry_pose=odom_in_world(self.start, odo) if odo is not None else None,
            target_xy=_target_xy(step), gripper=self.gripper,
            truth=self._truth(truth, self.frames.behavior.goal()),
            tracks=tracks_of(self.world, truth),
        )  # fmt: skip
        if self.wants_frames and step.image is not None:
            if self.colour_marks_kept:
                keep = step.image.ndim == 3
            else:  # every VIDEO_EVERY-th frame
                keep = self.camera_frames % VIDEO_EVERY == 0
                self.camera_frames += 1
            job = self.frames.job(step) if keep else None
            if job is not None:  # drawn and encoded on the recorder's video thread
                self.rec.frame_later(step.t, job, (step.image.shape[1], step.image.shape[0]))

    def close(self) -> None:
        pass  # the runner closes the recorder with the run's verdict

    def _truth(self, truth: Truth, goal: Goal) -> dict[str, float]:
        """The numbers the behaviour's figure compares with what it believed."""
        out: dict[str, float] = {}
        self.marker = goal.marker_id if goal.marker_id is not None else self.marker
        goal = replace(goal, marker_id=self.marker)
        name = self.world.controlled
        if name in truth.held:
            out["holding"] = 1.0 if truth.held[name] else 0.0
        if goal.kind in ("stand_off", "park"):
            e = (stand_off_errors(self.world, goal.marker_id, goal.distance)
                 if goal.kind == "stand_off" else park_errors(self.world, goal.marker_id))  # fmt: skip
            out["distance_error_m"], out["heading_error_rad"] = e
        if goal.kind == "stop_in_view":
            seen = self.evaluation.markers_in_view()
            hit = seen if goal.marker_id is None else seen & {goal.marker_id}
            out["marker_in_view"] = 1.0 if hit else 0.0
        return out


def _target_xy(step: LoopStep) -> tuple[float, float] | None:
    """The behaviour's target marker in base_link as perceived this step (x_R, y_R)."""
    tid = step.telemetry.get("target_id", math.nan)
    if not math.isfinite(tid):
        return None
    m = next((m for m in step.observation.markers if m.id == int(tid)), None)
    return None if m is None else (m.x_R, m.y_R)


def _moving_markers(world: World) -> list[int]:
    """Markers that move on their own (a path, not a mount)."""
    return [m.id for m in world.scene.markers if m.motion is not None and m.mount is None]


def tracks_of(world: World, truth: Truth) -> dict[str, tuple[float, float, float]]:
    """True planar poses of what moves besides the controlled robot: the other robots, the
    objects (a box can be carried) and the markers on a path; for the report only."""
    out = {n: (r.x, r.y, r.theta) for n, r in truth.robots.items() if n != world.controlled}
    for name, T in truth.object_poses.items():
        out[name] = (float(T[0, 3]), float(T[1, 3]), math.atan2(T[1, 0], T[0, 0]))
    for mid in _moving_markers(world):
        M = truth.marker_poses.get(mid)
        if M is not None:  # its yaw: where the face looks (+z)
            out[f"marker_{mid}"] = (float(M[0, 3]), float(M[1, 3]), math.atan2(M[1, 2], M[0, 2]))
    return out


def marker_tracks(world: World) -> dict[int, str]:
    """The thing each marker moves with (a robot, an object, its own path), by id."""
    out = {m.id: m.mount for m in world.scene.markers if m.mount is not None}
    out.update({mid: f"marker_{mid}" for mid in _moving_markers(world)})
    return out


# the parameters a title names (besides those the user set): distances to keep, gains
_HEADLINE_NAMES = ("d_desired", "follow_distance")


def headline_params(bhv: Behavior[Any], given: Mapping[str, Any]) -> dict[str, str]:
    """The behaviour's headline parameters, as a user writes them with their units: the
    stand-off distance and the gains (unit 1/s), else the search rate; then those the user
    set with -p."""
    specs = param_specs(type(bhv.params))
    names = [n for n in _HEADLINE_NAMES if n in specs]
    names += [n for n in specs if specs[n].check.unit == "1/s"]
    names = names or [n for n in specs if n == "search_w"]
    names += [n for n in given if n in specs and n not in names]
    out = {}
    for n in names:
        v = getattr(bhv.params, n)
        unit = specs[n].check.unit.split(",")[0]  # "rad/s, not 0" -> rad/s
        text = f"{v:g}" if isinstance(v, float) else str(v)
        out[n] = f"{text} {unit}".strip() if v is not None else "any"
    return out


class _LiveView:
    wants_frames = True

    def __init__(self, title: str, frames: _Frames) -> None:
        from markerservo.report.live import LiveView

        self.view = LiveView(title)
        self.frames = frames

    def on_step(self, step: LoopStep) -> None:
        self.view.update(
            step.t, self.frames.of(step), step.telemetry.get("distance_error_m", math.nan),
            step.telemetry.get("heading_error_rad", math.nan), step.state,
        )  # fmt: skip

    def close(self) -> None:
        self.view.close()


class _Mcap:
    """The run as ROS 2 messages in an MCAP file, for Foxglove (``ros.record.RunMcap``):
    camera, detections, TF, odometry, commands, state, and the truth under /sim/truth."""

    wants_frames = True

    def __init__(self, path: Path, world: World, camera: str) -> None:
        from markerservo.ros.record import RunMcap

        r0 = world.truth().robots[world.controlled]  # odometry starts at the start pose
        fixed = world.cameras[camera].robot is None  # a fixed camera: its believed pose
        self.mcap = RunMcap(
            path, camera, (r0.x, r0.y, r0.theta), world.belief.poses[camera] if fixed else None
        )
        self.world = world
        self.broken = False

    def on_step(self, step: LoopStep) -> None:
        try:
            self._write(step)
        except OSError as exc:  # e.g. no space left: an unfinished MCAP is no MCAP
            self.broken = True
            self.mcap.discard()
            raise OutputError(f"cannot write {self.mcap.path}: {exc}") from exc

    def _write(self, step: LoopStep) -> None:
        if self.broken:
            return
        truth = self.world.truth()
        r = truth.robots[self.world.controlled]
        self.mcap.step(step, (r.x, r.y, r.theta), truth.marker_poses)

    def close(self) -> None:
        if self.broken:
            return
        try:
            self.mcap.close()
        except OSError as exc:
            self.broken = True
            self.mcap.discard()
            raise OutputError(f"cannot finish {self.mcap.path}: {exc}") from exc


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


def _goal_distance(goal: Goal) -> float | None:
    """The distance a behaviour's figure draws: chase's d_desired, the hand-over's radius."""
    if goal.kind == "stand_off":
        return goal.distance
    return RELEASE_RADIUS_M if goal.kind == "handover" else None


def _recorder(
    config: RunConfig, world: World, bhv: Behavior[Any], limits: RobotLimits
) -> RunRecorder:
    from markerservo.report.recorder import RunRecorder

    goal = bhv.goal()
    rec = RunRecorder(
        config.out_dir or Path("."),
        behavior=bhv.name, scene=str(config.scene), seed=config.seed,
        fps=1.0 / world.dt / VIDEO_EVERY, video=config.video, limits=_limits_dict(limits),
        state_events=False, goal_states=bhv.contract.goal_states,
        distance_tolerance_m=goal.distance_tolerance,
        heading_tolerance_rad=goal.heading_tolerance,
        parameters=headline_params(bhv, config.params), goal_kind=goal.kind,
        goal_distance_m=_goal_distance(goal), marker_tracks=marker_tracks(world),
        background_video=True,
    )  # fmt: skip
    _geometry(world, rec)
    return rec


def step_world(world: World, loop: ServoLoop, camera: str) -> tuple[SimObservation, LoopStep]:
    """One simulator step driving the loop: the world moves under the last command sent
    and renders; the loop answers the new frame (if ``camera`` delivered one)."""
    sim = world.step(loop.last_command)
    step = loop.step(
        sim.images.get(camera), sim.time, sim.odometry, world.dt,
        stamp=sim.stamps.get(camera, sim.time),
    )  # fmt: skip
    return sim, step


def _drive(
    world: World, loop: ServoLoop, camera: str, config: RunConfig, progress: ProgressFn | None
) -> str | None:
    """Step world and loop until the behaviour is done, held a goal state for the settle
    time, or time runs out; what interrupted it ("user" for Ctrl-C, or the signal's name
    from an ``Interrupted``), None when nothing did."""
    bhv = loop.behavior
    goal_since = math.nan
    try:
        while world.time < config.duration - 1e-9 and not bhv.done:
            if bhv.state in bhv.contract.goal_states:
                goal_since = world.time if math.isnan(goal_since) else goal_since
                if config.settle_s is not None and world.time - goal_since >= config.settle_s:
                    break
            else:
                goal_since = math.nan
            # a signal lands between steps, never inside one: an observer halfway through
            # writing a video frame or an MCAP chunk would leave a broken file
            with signals.held():
                sim, _ = step_world(world, loop, camera)
                if progress is not None:
                    progress(sim.time, bhv.state)
            # the command held signals from its start: a run directory with a first frame
            # exists now, so an interrupt from then on (or one held since) ends it complete
            signals.release()
    except KeyboardInterrupt as exc:
        return exc.signal_name if isinstance(exc, Interrupted) else "user"
    return None


def _verdict(bhv: Behavior[Any], t: float, config: RunConfig, by: str | None) -> tuple[bool, str]:
    """What the behaviour believes: (its own success, why)."""
    at_goal = bhv.state in bhv.contract.goal_states
    success = (bool(bhv.success) or (not bhv.done and at_goal)) and by is None
    if by is not None:
        return success, f"interrupted by {by} at {t:.1f} s in state {bhv.state}"
    if bhv.reason:
        return success, bhv.reason
    if at_goal:
        return success, f"holding {bhv.state} at {t:.1f} s"
    return success, f"time limit of {config.duration:g} s reached in state {bhv.state}"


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
    bhv = behavior or make_behavior(config.behavior, **config.params)
    world = world or World.from_scene(
        config.scene, seed=config.seed, realtime=config.realtime, overrides=config.scene_overrides,
        profile=profile_for(config.profile, config.scene),
    )  # fmt: skip
    loop, camera = build_loop(
        world, bhv, config.backend, MarkerTracker() if config.tracker else None, config.calibrate
    )
    # gray frames unless something shows colour or the behaviour reads it (detection needs
    # only gray; a gray render costs a third); a video alone needs only the frames it keeps
    every_frame = bhv.contract.needs_image or config.view or config.record is not None
    video = config.video and config.out_dir is not None
    for name in world.cameras:
        world.set_color(name, (every_frame or video) and name == camera,
                        every=1 if every_frame else VIDEO_EVERY)  # fmt: skip
    frames = _Frames(bhv)
    # before the recorder: a window that cannot open must not leave a half run directory
    if config.view:
        loop.observers.append(_LiveView(f"markerservo {bhv.name} in {config.scene}", frames))
    if config.record is not None:
        loop.observers.append(_Mcap(config.record, world, camera))
    rec = _recorder(config, world, bhv, loop.limiter.limits) if config.out_dir is not None else None
    evaluation = RunEvaluation(world, camera, watch_view=bhv.goal().kind == "stop_in_view",
                               goal_states=bhv.contract.goal_states)  # fmt: skip
    if rec is not None:
        loop.observers.append(_Recording(rec, world, frames, config.video, evaluation, camera))
    loop.observers.append(evaluation)
    wall0 = time.monotonic()
    try:
        by = _drive(world, loop, camera, config, progress)
    except OutputError as exc:  # the disk filled mid-run: stop, keep what is whole, say so
        with signals.held():
            raise _after_output_error(
                exc, config, world, bhv, loop, evaluation, rec, wall0
            ) from exc
    except BaseException:
        with signals.held():
            world.step(Command.stop(loop.last_command.gripper))
            loop.close()
        raise
    with signals.held():
        return _finish(config, world, bhv, loop, evaluation, rec, by, wall0)


def _after_output_error(
    exc: OutputError, config: RunConfig, world: World, bhv: Behavior[Any], loop: ServoLoop,
    evaluation: RunEvaluation, rec: RunRecorder | None, wall0: float,
) -> OutputError:  # fmt: skip
    """The run ended because an output could not be written: the robot is stopped and the
    report written as far as it can be; the error to raise says what is kept."""
    t = world.time
    try:
        result = _finish(config, world, bhv, loop, evaluation, rec, "a write error", wall0)
    except OutputError as during_report:
        return OutputError(f"{exc} at {t:.1f} s; the run stopped there; {during_report}")
    kept = ", ".join(result.metrics.get("files", []))
    where = f"; {config.out_dir}/ keeps {kept}" if config.out_dir is not None else ""
    return OutputError(f"{exc} at {t:.1f} s; the run stopped there{where}; free some space "
                       "or choose another place to write")  # fmt: skip


def _finish(
    config: RunConfig, world: World, bhv: Behavior[Any], loop: ServoLoop,
    evaluation: RunEvaluation, rec: RunRecorder | None, by: str | None, wall0: float,
) -> RunResult:  # fmt: skip
    """Stop the robot, judge the run and write its report (signals held by the caller);
    ``by``: what interrupted the run, if anything."""
    interrupted = by is not None
    # The robot is never left moving: one zero command closes every run. It carries the
    # behaviour's last gripper request (a behaviour that ends by opening its gripper).
    world.step(Command.stop(loop.last_command.gripper))
    loop.close()
    t_end = world.time
    settle(world)  # judged where the robot comes to rest
    extra = evaluation.metrics(bhv)
    extra["real_time_factor"] = t_end / max(time.monotonic() - wall0, 1e-9)
    # the world's time after the closing stop, with a run directory or without (the
    # recorder's own would end at its last sample, a step earlier)
    extra["sim_time_s"] = t_end
    extra["sensing"] = {"profile": world.sensing.profile, **world.sensing.drawn}
    extra.update(bhv.run_metrics())
    believed, reason = _verdict(bhv, t_end, config, by)
    judged = evaluation.verdict(bhv, interrupted)
    # success is what truly happened; the behaviour's own belief is kept beside it
    success = believed if judged.success is None else judged.success
    extra.update(behaviour_success=believed, judge=judged.why)
    # as the recorder counts it: the first step in a goal state, for a successful run
    extra["time_to_goal_s"] = evaluation.goal_reached_s if success else None
    if judged.success is not None and judged.success != believed and not interrupted:
        reason = f"{judged.why} (the behaviour reported {'success' if believed else 'failure'}: {reason})"
        if rec is not None:
            rec.event(t_end, "judge", success=judged.success, behaviour_success=believed,
                      why=judged.why)  # fmt: skip
    if rec is None:
        metrics = {"behavior": bhv.name, "success": success, "reason": reason, **extra}
        return RunResult(metrics, None, interrupted)
    for name, img in bhv.artifacts().items():
        # map.png is the recorder's metric map (the plan, the drive, a scale); the
        # behaviour's own map, in the camera's pixels, is kept beside it
        rec.add_image("map_camera.png" if name == "map.png" else name, img)
    planned = bhv.planned_path()
    if planned is not None:
        rec.set_planned_path(planned.tolist())
    metrics = rec.close(
        success=success, reason=reason, extra_metrics=extra, interrupted=interrupted
    )
    return RunResult(metrics, config.out_dir, interrupted)


def summarize_params(params: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in params.items()) or "defaults"
