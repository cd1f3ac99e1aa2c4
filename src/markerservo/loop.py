"""One servo step for every shell: image -> perception -> (tracker) -> behaviour -> limiter.

The simulator runner, the benchmarks and the ROS servo node all drive a ``ServoLoop``; none
of them steps a behaviour itself. As in Gymnasium, there is one ``step`` and everything
else is composed around it: observers (the run recorder, the live window, the MCAP
recording, the simulator's ground-truth evaluation) are handed every ``LoopStep`` and
never change what the robot is sent.

Two kinds of camera, from the behaviour's ``contract``. Onboard: the camera rides on the
robot (``T_base_cam``) and the behaviour gets marker poses in base_link, through the
optional tracker. Fixed: the camera is in the world; the behaviour is given its calibration
and pose once (``set_camera``), gets the frame when its contract says ``needs_image``,
and perception only runs when an observer draws the frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from markerservo.behaviors.base import Behavior, Transition
from markerservo.camera import CameraModel
from markerservo.control.limits import Limiter
from markerservo.markers import ColorOrder, Detector
from markerservo.messages import Command, Observation, Odometry
from markerservo.perception import Percept, Perception
from markerservo.pose import MarkerSizes
from markerservo.roi_tracking import RoiConfig
from markerservo.tracking import MarkerTracker

# On by default: the same detections as whole frames (corners to ~1e-3 px), no marker
# missed or late in the closed-loop runs of benchmarks/bench_roi.py, at a fraction of the
# cost while markers are in view.
DEFAULT_ROI = RoiConfig()


@dataclass(frozen=True, eq=False)
class LoopStep:
    """Everything one step produced, for the observers."""

    t: float
    image: NDArray[Any] | None  # this step's new frame (None: no frame this step)
    percept: Percept | None  # detections and poses of the frame, when perception ran
    observation: Observation  # what the behaviour was given
    raw: Command  # the behaviour's command
    command: Command  # after the limiter: what the robot is sent
    state: str
    telemetry: dict[str, float]
    target_seen: bool  # the behaviour's target was in this frame (False without a frame)
    events: list[Transition]  # state changes during this step
    camera: CameraModel  # the calibration perception used


class StepObserver(Protocol):
    """Something that watches the loop: it is handed each step, then closed once."""

    wants_frames: bool  # perception must run on every frame (to draw it), fixed camera too

    def on_step(self, step: LoopStep) -> None: ...

    def close(self) -> None: ...


@dataclass
class ServoLoop:
    """Perception, the optional tracker, the behaviour and the limiter, as one ``step``.

    Build it with ``ServoLoop.onboard`` or ``ServoLoop.fixed`` (or ``for_behavior``, which
    picks by the behaviour's contract).
    """

    behavior: Behavior[Any]
    perception: Perception
    limiter: Limiter
    tracker: MarkerTracker | None = None
    observers: list[StepObserver] = field(default_factory=list)
    last_command: Command = field(default_factory=Command.stop)  # the latest sent
    _T_world_cam: NDArray[np.float64] | None = None  # a fixed camera's pose, when known

    @property
    def fixed_camera(self) -> bool:
        return self.behavior.contract.camera == "fixed"

    @classmethod
    def for_behavior(
        cls,
        behavior: Behavior[Any],
        camera: CameraModel,
        detector: Detector,
        sizes: MarkerSizes,
        limiter: Limiter,
        *,
        T_base_cam: NDArray[Any] | None = None,
        T_world_cam: NDArray[Any] | None = None,
        tracker: MarkerTracker | None = None,
        max_reprojection_error_px: float = 3.0,
        roi: RoiConfig | None = DEFAULT_ROI,
    ) -> ServoLoop:
        """The loop the behaviour's contract asks for: an onboard camera at ``T_base_cam``
        (with the optional ``tracker``), or a fixed one at ``T_world_cam`` (None: unknown).
        ``roi``: detection on regions of interest (``markerservo.roi_tracking``; None: every
        frame read whole)."""
        fixed = behavior.contract.camera == "fixed"
        # marker poses in base_link mean nothing for a fixed camera: detections are drawn
        T = np.eye(4) if fixed or T_base_cam is None else np.asarray(T_base_cam, np.float64)
        perception = Perception(camera, detector, sizes, T, max_reprojection_error_px, roi=roi)
        loop = cls(behavior, perception, limiter, None if fixed else tracker)
        loop._T_world_cam = None if T_world_cam is None else np.asarray(T_world_cam, np.float64)
        if fixed:
            behavior.set_camera(camera, loop._T_world_cam)
        return loop

    def set_camera(self, camera: CameraModel) -> None:
        """A new calibration (a changed CameraInfo): perception uses it from the next step,
        and a fixed-camera behaviour is given it (with the camera's pose in the world)."""
        self.perception = replace(self.perception, camera=camera)
        if self.fixed_camera:
            self.behavior.set_camera(camera, self._T_world_cam)

    @property
    def wants_frames(self) -> bool:
        return any(o.wants_frames for o in self.observers)

    def step(
        self,
        image: NDArray[Any] | None,
        t: float,
        odometry: Odometry | None,
        dt: float,
        stamp: float | None = None,
        color: ColorOrder = "bgr",
    ) -> LoopStep:
        """One control step at time ``t`` (s): ``image`` is a new frame taken at ``stamp``
        (default ``t``) or None when no frame arrived since the last step; ``dt`` is the
        control period the limiter ramps over. Observers see the step before it returns."""
        b = self.behavior
        percept = None
        if image is not None and (not self.fixed_camera or self.wants_frames):
            percept = self.perception.perceive(
                image, t if stamp is None else stamp, odometry, color
            )
        markers: Sequence[Any] = ()
        if percept is not None and not self.fixed_camera:
            seen = percept.observation
            markers = (seen if self.tracker is None else self.tracker.update(seen)).markers
        obs = Observation(
            t=t, markers=tuple(markers), odometry=odometry, camera=self.perception.camera,
            T_base_cam=self.perception.T_base_cam, image_seen=image is not None,
            image=image if b.contract.needs_image else None,
        )  # fmt: skip
        raw = b.step(obs)
        cmd = self.limiter.apply(raw, dt)
        self.last_command = cmd
        step = LoopStep(
            t=t, image=image, percept=percept, observation=obs, raw=raw, command=cmd,
            state=b.state, telemetry=b.telemetry(),
            target_seen=image is not None and b.target_seen(obs), events=b.pop_events(),
            camera=self.perception.camera,
        )  # fmt: skip
        for o in self.observers:
            o.on_step(step)
        return step

    def close(self) -> None:
        """Close every observer (each one even when another fails)."""
        errors: list[BaseException] = []
        for o in self.observers:
            try:
                o.close()
            except Exception as exc:  # the others must still close
                errors.append(exc)
        if errors:
            raise errors[0]
