"""The chase behaviour in closed loop on rendered images: sim 'chase' scene -> perception ->
chase -> Limiter.

Issue 4 must-show: 50 seeded starts with the marker 0.5-3 m away at any bearing (behind the
robot included) all end STOPPED within seed 000's thresholds, judged against ground truth;
and a marker moving sideways at 0.1 m/s stays in view in >= 95 % of frames after first sight.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from markerservo.behaviors import make_behavior
from markerservo.behaviors.chase import STOPPED, TRACK
from markerservo.runner import RunConfig, build_loop, run, step_world
from markerservo.sim.world import World

sim = pytest.importorskip("markerservo.sim")


def test_chase_scene_stops_20cm_in_front_of_the_marker() -> None:
    world = sim.World.from_scene("chase", seed=0)
    behavior = make_behavior("chase")
    loop, name = build_loop(world, behavior)
    assert name == "front"
    t_stop = None
    for _ in range(int(25 / world.dt)):
        so, step = step_world(world, loop, name)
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


def random_start(seed: int) -> dict[str, object]:
    """Scene overrides: the marker on a wall-free spot, the robot 0.5-3 m in front of its face
    (within 40 deg of its normal, so the face is readable) with any heading."""
    rng = np.random.default_rng(1000 + seed)
    distance = rng.uniform(0.5, 3.0)
    off_normal = rng.uniform(-math.radians(40), math.radians(40))
    bearing = rng.uniform(-math.pi, math.pi)  # where the marker is, seen from the robot
    facing = math.pi  # the marker at x = 2.5 looks towards -x
    mx, my = 2.5, 0.0
    rx = mx + distance * math.cos(facing + off_normal)
    ry = my + distance * math.sin(facing + off_normal)
    to_marker = math.atan2(my - ry, mx - rx)
    heading = to_marker - bearing
    return {
        "room": {"size": [7.0, 7.0], "center": [0.0, 0.0]},
        "robots": {"tb3": {"pose": [rx, ry, math.degrees(heading)]}},
        "markers": [
            {"id": 0, "size": 0.10, "upright": {"x": mx, "y": my, "z": 0.10, "facing_deg": 180.0}}
        ],
    }


@pytest.mark.parametrize("seed", range(50))
def test_chase_from_a_random_start_stops_within_the_seed_thresholds(seed: int) -> None:
    world = World.from_scene("chase", seed=seed, overrides=random_start(seed))
    result = run(RunConfig("chase", "chase", seed=seed, duration=60.0, out_dir=None), world=world)
    m = result.metrics
    assert m["state"] == "STOPPED", m["reason"]
    assert m["success"]
    assert abs(m["true_final_distance_error_m"]) < 0.05, m
    assert abs(m["true_final_heading_error_deg"]) < 10.0, m
    assert m["collisions"] == 0


LATERAL = {
    # the marker crosses the robot's view 1.4 m ahead, sliding +-0.3 m sideways at 0.1 m/s
    "robots": {"tb3": {"pose": [-0.8, 0.0, 0.0]}},
    "markers": [
        {
            "id": 0,
            "size": 0.10,
            "upright": {"x": 0.6, "y": 0.0, "z": 0.10, "facing_deg": 180.0},
            "motion": {"path": [[0.6, -0.3], [0.6, 0.3]], "speed": 0.1, "mode": "pingpong"},
        }
    ],
}


def test_lateral_marker_at_0p1_m_s_stays_in_view() -> None:
    """At a 0.5 m following distance the P-law keeps the sliding marker in view. (At the
    seed's 0.2 m a 10 cm marker fills the 62 deg view, so any sideways motion of its own
    width takes it out: that is the answer to seed question 3, see `bench lateral`.)"""
    world = World.from_scene("chase_moving", seed=3, overrides=LATERAL)
    result = run(
        RunConfig("chase", "chase_moving", seed=3, duration=40.0, out_dir=None, settle_s=None,
                  params={"d_desired": 0.5}),
        world=world,
    )  # fmt: skip
    assert result.metrics["seen_after_first_sight"] >= 0.95, result.metrics


EXPOSURE_S = 0.04  # a 40 ms exposure: the search spin smears the marker over ~10 px


def _blurred(seed: int) -> World:
    overrides = random_start(seed)
    overrides["cameras"] = {"front": {"effects": {"exposure": EXPOSURE_S, "blur_samples": 6}}}
    return World.from_scene("chase", seed=seed, overrides=overrides)


@pytest.mark.parametrize("seed", [1, 2, 6])
def test_the_stop_and_look_search_finds_the_marker_through_motion_blur(seed: int) -> None:
    """Starts where turning all the time never decodes the smeared marker (the search
    runs out of time in SEARCH); holding still between turns takes sharp frames."""
    cfg = RunConfig("chase", "chase", seed=seed, duration=60.0, out_dir=None)
    spin = run(replace(cfg, params={"search_look_s": 0.0}), world=_blurred(seed)).metrics
    assert not spin["success"] and spin["state"] == "SEARCH", spin["judge"]
    m = run(cfg, world=_blurred(seed)).metrics
    assert m["success"] and m["state"] == "STOPPED", m["judge"]
    assert abs(m["true_final_distance_error_m"]) < 0.05
