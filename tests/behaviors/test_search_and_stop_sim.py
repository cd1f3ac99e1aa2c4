"""Search-and-stop in closed loop on rendered images: the marker taken away and brought back
in the sim 'chase' scene (seed 000 task 2)."""

from __future__ import annotations

import pytest

from markerservo.behaviors import make_behavior
from markerservo.runner import build_loop, step_world

sim = pytest.importorskip("markerservo.sim")


def test_search_and_stop_in_the_sim_stop_resume_stop() -> None:
    world = sim.World.from_scene("chase", seed=1)
    b = make_behavior("search-and-stop")
    loop, name = build_loop(world, b)
    hidden_at = shown_at = None
    for k in range(int(30 / world.dt)):
        so, step = step_world(world, loop, name)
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
