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


def test_search_and_stop_in_the_sim_stop_resume_stop() -> None:
    world = sim.World.from_scene("chase", seed=1)
    cam = world.cameras["front"]
    assert cam.T_base_cam is not None
    perception = Perception(cam.model, Detector("DICT_5X5_250"), MarkerSizes(0.10), cam.T_base_cam)
    b = make_behavior("search-and-stop")
    limiter = Limiter(TURTLEBOT3_BURGER)
    cmd = Command.stop()
    hidden_at = shown_at = None
    for k in range(int(30 / world.dt)):
        so = world.step(cmd)
        if "front" in so.images:
            obs, _ = perception.observe(so.images["front"], so.stamps["front"], so.odometry)
        else:
            obs = Observation(so.time, (), so.odometry, cam.model, cam.T_base_cam, False)
        cmd = limiter.apply(b.step(obs), world.dt)
        stops = [e for e in b.transitions if e.to_state == "STOPPED"]
        if hidden_at is None and stops and k > 10:
            world.set_marker_visible(0, False)  # take the marker away
            hidden_at = so.time
        if hidden_at is not None and shown_at is None and so.time > hidden_at + 3.0:
            world.set_marker_visible(0, True)  # back, but ~80° to the right of the view now
            shown_at = so.time
        if shown_at is not None and len(stops) >= 2:
            break
    moves = [(e.from_state, e.to_state) for e in b.transitions]
    print("search-and-stop sim:", [(round(e.t, 2), e.to_state) for e in b.transitions])
    assert moves[:3] == [("SEARCH", "STOPPED"), ("STOPPED", "SEARCH"), ("SEARCH", "STOPPED")]
    # it had turned away, so it found the marker again after (most of) a full turn
    assert b.transitions[2].t - b.transitions[1].t > 5.0
    assert (b.state == "STOPPED" and cmd.w == pytest.approx(0.0, abs=1e-9)) or cmd.w < 0.5
