"""The sim node's logic without ROS: stamps of a simulator paced by a wall timer (ROS
time = ``t0 + sim time``) and the ground truth it publishes on ``sim/truth``.

Pure, so the ROS 2 and ROS 1 sim nodes share it and tests need no middleware.
"""

from __future__ import annotations

from typing import Any

from markerservo.sim.world import World


def anchor(t0: float | None, now: float, sim_time: float, max_lag: float) -> tuple[float, float]:
    """``(t0, lag)`` after a step that ended at sim time ``sim_time`` and clock ``now``.

    The first step sets ``t0`` so that the sim's start is the clock's. A step that ends
    more than ``max_lag`` behind the clock (a slow or busy machine) moves ``t0`` forward
    by its lag (returned; else 0): the sim runs slower than real time, but its stamps stay
    within ``max_lag`` of the clock, so a subscriber's message-age check means what it
    says instead of refusing every frame once the lag has piled up.
    """
    if t0 is None:
        return now - sim_time, 0.0
    lag = now - (t0 + sim_time)
    if lag > max_lag:
        return t0 + lag, lag
    return t0, 0.0


def truth_dict(world: World, stamp: float) -> dict[str, Any]:
    """Ground truth as JSON: robot poses, marker poses (world frame), collisions, what each
    robot holds (tests and evaluation only: never a behaviour's input)."""
    tr = world.truth()
    return {
        "time": tr.time,
        "stamp": stamp,
        "controlled": world.controlled,
        "robots": {
            n: {"x": r.x, "y": r.y, "theta": r.theta, "v": r.v, "vy": r.vy, "w": r.w}
            for n, r in tr.robots.items()
        },
        "markers": {str(i): T.tolist() for i, T in tr.marker_poses.items()},
        "collisions": tr.collisions,
        "held": tr.held,
    }
