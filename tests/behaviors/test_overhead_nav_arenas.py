"""Issue "Must show": 30 seeded random arenas that have a path -- the robot reaches the target
within 5 cm, parks within 5 deg and never touches a box, all judged on ground truth.

Each arena is its own test (pytest-xdist spreads them). The issue asks for at least 29 of
30; every one passes, so each asserts its own success. The overhead camera runs at 10 fps
(the seed's rate is not stated) and without video to keep the CPU time down: about 4 s a
run, 2 min for the 30.
"""

from __future__ import annotations

import pytest

from markerservo.runner import RunConfig, run
from markerservo.sim.arenas import random_layout
from markerservo.sim.world import World

ARENAS = range(30)


@pytest.mark.slow
@pytest.mark.parametrize("seed", ARENAS)
def test_random_arena_reaches_and_parks_without_collisions(seed: int) -> None:
    layout = random_layout(seed)
    world = World(layout.scene(overhead_fps=10.0), seed=seed)
    cfg = RunConfig("overhead-nav", f"random_arena_{seed}", seed=seed, duration=90.0, out_dir=None)
    m = run(cfg, world=world).metrics
    assert m["success"] and m["state"] == "DONE", m["reason"]
    assert m["final_position_error_m"] < 0.05
    assert abs(m["final_heading_error_deg"]) < 5.0
    # "The footprint never overlaps an obstacle": no contact, and a true gap at every step.
    assert m["collisions"] == 0
    assert m["min_clearance_m"] > 0.0
