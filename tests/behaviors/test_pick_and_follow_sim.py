"""Seed 001 end to end in the simulator (issue 4's must-show): for each of the three boxes
the RoboMaster EP grasps it, carries it behind the Thymio, and puts it down within 0.3 m of
the Thymio once the Thymio has stopped at the end of its path. Judged on ground truth."""

from __future__ import annotations

import math

import pytest

from markerservo.behaviors import make_behavior
from markerservo.behaviors.pick_and_follow import (
    ALIGN,
    APPROACH,
    BACK_OFF,
    DONE,
    FOLLOW,
    GRASP,
    RELEASE,
    SEARCH,
)
from markerservo.runner import RunConfig, run
from markerservo.sim.world import World

RELEASE_RADIUS_M = 0.3  # issue 4: "released within 0.3 m of the Thymio"


@pytest.mark.parametrize("box_id", [55, 56, 57])
def test_pick_carry_and_release_next_to_the_thymio(box_id: int) -> None:
    box = f"box_{box_id}"
    world = World.from_scene("robomaster_pick", seed=0)
    start = world.truth().object_poses[box][:3, 3].copy()
    bhv = make_behavior("pick-and-follow", box_id=box_id)
    held: list[tuple[float, str, str | None]] = []  # (t, state, what the jaws hold)
    thymio_speed_at_release: list[float] = []

    def progress(t: float, state: str) -> None:
        truth = world.truth()
        held.append((t, state, truth.held["robomaster"]))
        if state == RELEASE:
            th = truth.robots["thymio"]
            thymio_speed_at_release.append(math.hypot(th.v, th.vy) + abs(th.w))

    result = run(
        RunConfig("pick-and-follow", "robomaster_pick", seed=0, duration=70.0, out_dir=None),
        progress=progress,
        behavior=bhv,
        world=world,
    )
    m = result.metrics
    assert m["success"], m["reason"]
    assert bhv.state == DONE
    states = [ALIGN] + [tr.to_state for tr in bhv.transitions]
    assert [s for i, s in enumerate(states) if i == 0 or s != states[i - 1]] == [
        ALIGN, APPROACH, GRASP, BACK_OFF, SEARCH, FOLLOW, RELEASE, DONE,
    ]  # fmt: skip

    # Ground truth: the jaws held this box (and only it) from BACK_OFF through RELEASE ...
    carrying = [h for _, s, h in held if s in (BACK_OFF, SEARCH, FOLLOW)]
    assert carrying and all(h == box for h in carrying)
    assert {h for _, _, h in held} <= {None, box}
    assert all(h is None for _, s, h in held if s in (ALIGN, APPROACH))
    # ... and nothing at the end: the box is down, on the floor, moved well away from its stand
    truth = world.truth()
    assert truth.held["robomaster"] is None
    T_box = truth.object_poses[box]
    assert T_box[2, 3] == 0.0  # its base on the floor (box 56 and 57 started on stands)
    assert math.dist(T_box[:2, 3], start[:2]) > 1.0
    # released next to the Thymio, which had stopped at the end of its path
    th = truth.robots["thymio"]
    d = math.hypot(T_box[0, 3] - th.x, T_box[1, 3] - th.y)
    assert d < RELEASE_RADIUS_M, f"box {box_id} put down {d:.3f} m from the Thymio"
    assert m["box_moved"] == box and m["box_held_at_end"] is False
    assert m["true_release_distance_m"] == pytest.approx(d)
    assert thymio_speed_at_release and max(thymio_speed_at_release) < 1e-6
    assert m["collisions"] == 0
