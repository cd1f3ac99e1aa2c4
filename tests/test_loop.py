"""ServoLoop (markerservo.loop): one step from image to limited command, observers beside."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from markerservo.behaviors import Behavior, Contract, make_behavior
from markerservo.camera import CameraModel
from markerservo.control.limits import Limiter, limits_for
from markerservo.loop import LoopStep, ServoLoop
from markerservo.markers import Detector
from markerservo.messages import Command, Observation
from markerservo.pose import MarkerSizes
from markerservo.sim.world import World
from markerservo.tracking import MarkerTracker


class Watcher:
    def __init__(self, wants_frames: bool = False) -> None:
        self.wants_frames = wants_frames
        self.steps: list[LoopStep] = []
        self.closed = 0

    def on_step(self, step: LoopStep) -> None:
        self.steps.append(step)

    def close(self) -> None:
        self.closed += 1


def _chase_frame() -> tuple[World, np.ndarray]:
    world = World.from_scene("chase", seed=0)
    for _ in range(10):
        sim = world.step(Command.stop())
        if "front" in sim.images:
            return world, sim.images["front"]
    raise AssertionError("no frame")


def _onboard(behavior: Behavior[Any], tracker: MarkerTracker | None = None) -> ServoLoop:
    world, _ = _chase_frame()
    cam = world.cameras["front"]
    return ServoLoop.for_behavior(
        behavior, cam.model, Detector("5X5_250"), MarkerSizes(0.1),
        Limiter(limits_for("turtlebot3_burger")), T_base_cam=cam.T_base_cam, tracker=tracker,
    )  # fmt: skip


def test_one_step_perceives_steps_the_behaviour_and_limits_its_command() -> None:
    _, image = _chase_frame()
    watcher = Watcher()
    loop = _onboard(make_behavior("chase", k_lin=15.0, v_max=3.0))  # a law far over the limit
    loop.observers.append(watcher)
    step = loop.step(image, 1.0, None, 0.1)
    assert [m.id for m in step.observation.markers] == [0]
    assert step.percept is not None and step.target_seen
    lim = limits_for("turtlebot3_burger")
    assert step.raw.v > lim.v_max  # what the behaviour asked for ...
    assert 0 < step.command.v <= lim.v_max  # ... and what the robot is sent
    assert loop.last_command == step.command
    assert watcher.steps == [step] and step.events  # SEARCH -> TRACK was logged this step
    # no frame: no perception, the behaviour still steps (and repeats its last command)
    quiet = loop.step(None, 1.1, None, 0.1)
    assert quiet.percept is None and not quiet.observation.image_seen and not quiet.target_seen
    loop.close()
    assert watcher.closed == 1


def test_the_tracker_sits_between_perception_and_behaviour() -> None:
    _, image = _chase_frame()
    loop = _onboard(make_behavior("chase"), tracker=MarkerTracker())
    first = loop.step(image, 1.0, None, 0.1)
    # the tracker confirms a new id on its second sighting: raw perception saw it at once
    assert first.percept is not None and first.percept.observation.markers
    assert not first.observation.markers
    assert loop.step(image, 1.1, None, 0.1).observation.markers


@dataclass(frozen=True)
class NoParams:
    pass


class Overhead(Behavior[NoParams]):
    """A fixed-camera behaviour that records what the loop gives it."""

    name = "overhead-probe"
    params_type = NoParams
    contract = Contract(camera="fixed", needs_image=True)

    def reset(self) -> None:
        super().reset()
        self.cameras: list[tuple[CameraModel, Any]] = []
        self.seen: list[Observation] = []

    def set_camera(self, camera: CameraModel, T_world_cam: Any) -> None:
        self.cameras.append((camera, T_world_cam))

    def _step(self, obs: Observation) -> Command:
        self.seen.append(obs)
        return Command(0.1, 0.0, 0.0)


def test_a_fixed_camera_behaviour_gets_its_calibration_and_the_frame() -> None:
    world = World.from_scene("overhead_arena")
    spec = world.scene.cameras[0]
    image = next(s.images["overhead"] for s in iter(lambda: world.step(Command.stop()), None)
                 if "overhead" in s.images)  # fmt: skip
    bhv = Overhead()
    T = np.asarray(spec.pose)
    loop = ServoLoop.for_behavior(
        bhv, spec.model, Detector("5X5_250"), MarkerSizes(0.15),
        Limiter(limits_for("turtlebot3_burger")), T_world_cam=T,
        tracker=MarkerTracker(),  # ignored: marker poses in base_link mean nothing here
    )  # fmt: skip
    assert loop.tracker is None and len(bhv.cameras) == 1
    assert bhv.cameras[0][0] is spec.model and np.allclose(bhv.cameras[0][1], T)
    step = loop.step(image, 0.1, None, 0.1)
    assert bhv.seen[-1].image is image and bhv.seen[-1].markers == ()
    assert step.percept is None  # nobody draws the frame: perception does not run
    loop.observers.append(Watcher(wants_frames=True))
    assert {d.id for d in loop.step(image, 0.2, None, 0.1).percept.detections} == {0, 1}
    # a new calibration reaches the behaviour with the camera's pose
    other = spec.model.with_size(640, 480)
    loop.set_camera(other)
    assert bhv.cameras[-1][0] is other and np.allclose(bhv.cameras[-1][1], T)


def test_a_fixed_camera_behaviour_without_set_camera_is_a_clear_error() -> None:
    class Forgot(Overhead):
        name = "forgot"

        def set_camera(self, camera: CameraModel, T_world_cam: Any) -> None:
            Behavior.set_camera(self, camera, T_world_cam)

    with pytest.raises(Exception, match="must implement set_camera"):
        Forgot().set_camera(CameraModel.from_fov(640, 480, 60.0), None)
