"""Seed 000 task 3: SEARCH -> TRACK -> STOPPED, back to TRACK, LOST -> SEARCH to the last side."""

from __future__ import annotations

import math

import numpy as np
import pytest

from markerservo.behaviors import make_behavior
from markerservo.behaviors.chase import LOST, SEARCH, STOPPED, TRACK, ChaseBehavior
from markerservo.behaviors.synthetic import observation
from markerservo.errors import MarkerServoError
from markerservo.pose import DEFAULT_T_BASE_CAM, inv, rot_z, se3


def marker_facing_robot(x: float, y: float) -> np.ndarray:
    """An upright marker at (x, y, 0) in the world whose face looks along -x."""
    R = np.column_stack([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
    return se3(R, [x, y, 0.0])


class World:
    """Planar unicycle and markers; a marker is 'seen' when in a 60° cone ahead."""

    def __init__(self, marker_xy: tuple[float, float]) -> None:
        self.pose = [0.0, 0.0, 0.0]
        self.marker: tuple[float, float] | None = marker_xy

    def obs(self, t: float):  # type: ignore[no-untyped-def]
        if self.marker is None:
            return observation(t)
        x, y, th = self.pose
        T_world_cam = se3(rot_z(th), [x, y, 0.0]) @ DEFAULT_T_BASE_CAM
        T_cam_marker = inv(T_world_cam) @ marker_facing_robot(*self.marker)
        t_c = T_cam_marker[:3, 3]
        if t_c[2] <= 0 or abs(math.atan2(t_c[0], t_c[2])) > math.radians(30):
            return observation(t)
        return observation(t, {5: T_cam_marker})

    def move(self, v: float, w: float, dt: float) -> None:
        x, y, th = self.pose
        self.pose = [x + v * math.cos(th) * dt, y + v * math.sin(th) * dt, th + w * dt]


def run(b: ChaseBehavior, world: World, t0: float, t1: float, dt: float = 0.05) -> float:
    t = t0
    while t < t1:
        cmd = b.step(world.obs(t))
        assert cmd.is_finite() and abs(cmd.v) <= 0.22 and abs(cmd.w) <= 2.84
        assert cmd.v >= 0  # never reverses
        world.move(cmd.v, cmd.w, dt)
        t = round(t + dt, 10)
    return t


def test_search_track_stop_resume_lost_search() -> None:
    world = World((1.5, -1.0))  # out of view to the right at start
    b = ChaseBehavior(lost_timeout=0.5)
    cmd = b.step(world.obs(0.0))
    assert b.state == SEARCH and cmd.v == 0.0 and cmd.w == pytest.approx(0.5)
    t = run(b, world, 0.05, 40.0)
    states = [e.to_state for e in b.transitions]
    assert states[:2] == [TRACK, STOPPED]
    assert b.state == STOPPED
    # stopped 0.2 m in front of the marker, facing it within the seed thresholds
    tel = b.telemetry()
    assert abs(tel["distance_error_m"]) < 0.05 and abs(tel["heading_error_rad"]) < math.radians(10)
    x, y, _ = world.pose
    assert math.hypot(1.5 - x, -1.0 - y) == pytest.approx(0.2, abs=0.06)
    # the marker moves away: back to TRACK, then STOPPED again
    world.marker = (world.marker[0] + 0.5, world.marker[1])  # type: ignore[index]
    cmd = b.step(world.obs(t))
    assert b.state == TRACK and cmd.v > 0
    t = run(b, world, t + 0.05, t + 20.0)
    assert b.state == STOPPED
    # marker taken away: hold still (LOST), then search towards the side it was on
    last_bearing = b.telemetry()["heading_error_rad"]
    world.marker = None
    cmd = b.step(world.obs(t))
    assert b.state == LOST and cmd == cmd.stop()
    cmd = b.step(world.obs(t + 0.3))
    assert b.state == LOST and cmd.w == 0.0
    cmd = b.step(world.obs(t + 0.6))
    assert b.state == SEARCH
    assert cmd.w == pytest.approx(math.copysign(0.5, last_bearing))


def test_lost_search_direction_follows_the_last_bearing() -> None:
    b = ChaseBehavior(lost_timeout=0.2)
    left = se3(None, [-0.3, 0.0, 1.0])  # optical x negative: to the robot's left
    right = se3(None, [0.3, 0.0, 1.0])
    b.step(observation(0.0, {5: right}))
    b.step(observation(0.1))
    cmd = b.step(observation(0.4))
    assert b.state == SEARCH and cmd.w < 0  # last seen on the right
    b.step(observation(0.5, {5: left}))
    assert b.state == TRACK
    b.step(observation(0.6))
    cmd = b.step(observation(0.9))
    assert b.state == SEARCH and cmd.w > 0


def test_hysteresis_keeps_stopped_near_the_goal() -> None:
    b = ChaseBehavior()
    b.step(observation(0.0, {5: se3(None, [0.0, 0.0, 0.23])}))  # e_d 0.03: at goal
    assert b.state == STOPPED
    b.step(observation(0.1, {5: se3(None, [0.0, 0.0, 0.26])}))  # e_d 0.06 < 0.075 resume
    assert b.state == STOPPED
    cmd = b.step(observation(0.2, {5: se3(None, [0.0, 0.0, 0.30])}))  # e_d 0.10
    assert b.state == TRACK and cmd.v == pytest.approx(0.5 * 0.10)


def test_no_image_steps_keep_the_state_and_do_not_count_as_lost() -> None:
    b = ChaseBehavior(lost_timeout=0.2)
    b.step(observation(0.0, {5: se3(None, [0.0, 0.0, 1.0])}))
    assert b.state == TRACK
    for k in range(1, 5):
        cmd = b.step(observation(0.1 * k, image_seen=False))
        assert b.state == TRACK and cmd.v == pytest.approx(0.22)  # repeats while fresh
    cmd = b.step(observation(1.0, image_seen=False))
    assert b.state == TRACK and cmd.v == 0.0  # stale


def test_finish_on_goal() -> None:
    b = make_behavior("chase", finish_on_goal=True)
    b.step(observation(0.0, {5: se3(None, [0.0, 0.0, 0.22])}))
    assert b.done and b.success and "goal reached" in b.reason


def test_bad_params() -> None:
    with pytest.raises(MarkerServoError):
        make_behavior("chase", resume_distance=0.01)
    with pytest.raises(MarkerServoError):
        make_behavior("chase", k_lin=-1)
