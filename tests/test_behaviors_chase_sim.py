"""Closed loop on rendered images: sim 'chase' scene -> perception -> chase -> Limiter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from markerservo.behaviors import make_behavior
from markerservo.behaviors.chase import STOPPED, TRACK
from markerservo.runner import build_loop

sim = pytest.importorskip("markerservo.sim")


def _step(world, loop, name):  # type: ignore[no-untyped-def]
    """One simulator step driving the servo loop (what the runner does, without recording)."""
    so = world.step(loop.last_command)
    return so, loop.step(so.images.get(name), so.time, so.odometry, world.dt,
                         stamp=so.stamps.get(name, so.time))  # fmt: skip


def test_chase_scene_stops_20cm_in_front_of_the_marker() -> None:
    world = sim.World.from_scene("chase", seed=0)
    behavior = make_behavior("chase")
    loop, name = build_loop(world, behavior)
    assert name == "front"
    t_stop = None
    for _ in range(int(25 / world.dt)):
        so, step = _step(world, loop, name)
        cmd = step.command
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
    b = make_behavior("search-and-stop")
    loop, name = build_loop(world, b)
    hidden_at = shown_at = None
    for k in range(int(30 / world.dt)):
        so, step = _step(world, loop, name)
        cmd = step.command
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
