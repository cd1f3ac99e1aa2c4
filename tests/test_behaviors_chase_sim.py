"""Closed loop on rendered images: sim 'chase' scene -> perception -> chase -> Limiter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from markerservo.behaviors import make_behavior
from markerservo.behaviors.chase import STOPPED, TRACK
from markerservo.control.limits import TURTLEBOT3_BURGER, Limiter
from markerservo.markers import Detector
from markerservo.messages import Command, Observation
from markerservo.perception import Perception
from markerservo.pose import MarkerSizes

sim = pytest.importorskip("markerservo.sim")


def test_chase_scene_stops_20cm_in_front_of_the_marker() -> None:
    world = sim.World.from_scene("chase", seed=0)
    cam = world.cameras["front"]
    assert cam.T_base_cam is not None
    perception = Perception(cam.model, Detector("DICT_5X5_250"), MarkerSizes(0.10), cam.T_base_cam)
    behavior = make_behavior("chase")
    limiter = Limiter(TURTLEBOT3_BURGER)
    cmd = Command.stop()
    t_stop = None
    for _ in range(int(25 / world.dt)):
        so = world.step(cmd)
        if "front" in so.images:
            obs, _ = perception.observe(so.images["front"], so.stamps["front"], so.odometry)
            obs = Observation(obs.t, obs.markers, so.odometry, obs.camera, obs.T_base_cam)
        else:
            obs = Observation(so.time, (), so.odometry, cam.model, cam.T_base_cam, False)
        cmd = limiter.apply(behavior.step(obs), world.dt)
        if behavior.state == STOPPED:
            t_stop = so.time
            break
    assert t_stop is not None, [e.to_dict() for e in behavior.transitions]
    assert TRACK in [e.to_state for e in behavior.transitions]
    truth = world.truth()
    r = truth.robots[world.controlled]
    T_wm = truth.marker_poses[0]
    # the camera (4 cm ahead of the base) ends ~0.2 m from the marker, facing it
    cx, cy = r.x + 0.04 * math.cos(r.theta), r.y + 0.04 * math.sin(r.theta)
    d = math.hypot(T_wm[0, 3] - cx, T_wm[1, 3] - cy)
    bearing = math.atan2(T_wm[1, 3] - cy, T_wm[0, 3] - cx) - r.theta
    print(
        f"chase sim: stopped at t = {t_stop:.2f} s, distance {d:.3f} m, bearing {math.degrees(bearing):.1f} deg"
    )
    assert d == pytest.approx(0.2, abs=0.06)
    assert abs(math.remainder(bearing, 2 * math.pi)) < math.radians(12)
    assert np.isfinite(cmd.v)
