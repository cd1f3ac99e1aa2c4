"""The sim node's pure logic (markerservo.ros.sim_core): stamps close to the clock however
slow the machine."""

from __future__ import annotations

import pytest

from markerservo.ros.sim_core import anchor


def test_the_first_step_anchors_the_sim_start_to_the_clock() -> None:
    assert anchor(None, 100.0, 0.033, 0.05) == (pytest.approx(99.967), 0.0)


def test_jitter_within_max_lag_keeps_the_sims_own_intervals() -> None:
    t0, lag = anchor(100.0, 101.04, 1.0, 0.05)
    assert (t0, lag) == (100.0, 0.0)


def test_a_slow_machine_never_lets_the_lag_pile_up() -> None:
    """A sim at 70 % of real time: 30 steps of 1/30 s each take 1/21 s of clock. The
    stamps fall at most max_lag behind the clock (a servo with max_image_age 0.3 s and a
    camera latency of 0.15 s still takes its frames), and each catch-up is reported."""
    t0: float | None = None
    worst, caught = 0.0, 0
    for k in range(1, 301):
        now = 1000.0 + k / 21.0
        t0, lag = anchor(t0, now, k / 30.0, 0.05)
        caught += lag > 0
        worst = max(worst, now - (t0 + k / 30.0))
    assert worst <= 0.05
    assert caught >= 50  # the lag of 300 steps (~4.3 s) was absorbed in small steps


def test_a_step_stamps_frames_at_capture_and_odometry_at_its_end() -> None:
    from markerservo.messages import Command
    from markerservo.ros.sim_core import sim_step
    from markerservo.sim.world import World

    world = World.from_scene("chase", seed=0, profile=None)
    clock = iter([50.0, 50.2, 50.3])
    out = sim_step(world, Command(0.1, 0.0, 0.0), None, lambda: next(clock), 0.05)
    t0 = out.t0
    assert t0 == pytest.approx(50.0 - world.time)
    assert out.warning is None and out.truth is None
    assert out.images and all(s <= out.odom_stamp for _, _, s in out.images)
    assert out.odom_stamp == pytest.approx(50.0)
    # the next step ends 0.2 s of clock after the first one but only a step later in sim
    # time: it is re-anchored and says so; the truth is JSON when asked for
    out = sim_step(world, Command(0.1, 0.0, 0.0), t0, lambda: next(clock), 0.05, truth=True)
    assert out.t0 > t0 and out.warning is not None and "behind" in out.warning
    assert out.odom_stamp == pytest.approx(50.2)
    assert out.truth is not None and '"controlled"' in out.truth
    # no images when the node publishes none
    out = sim_step(world, Command.stop(), out.t0, lambda: next(clock), 0.05, images=False)
    assert out.images == []
