"""The sim node's logic without ROS: one step of a simulator paced by a wall timer, the
stamps of what it publishes (ROS time = ``t0 + sim time``) and the ground truth it
publishes on ``sim/truth``.

Pure, so the ROS 2 and ROS 1 sim nodes share it and tests need no middleware.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from markerservo.messages import Command, Odometry
from markerservo.sim.world import World


@dataclass(frozen=True)
class Outputs:
    """What one sim step publishes, stamped in ROS time: each camera's BGR frame, the
    odometry, the truth as JSON (None unless asked for); ``t0`` for the next step and a
    warning when the step was late."""

    t0: float
    images: list[tuple[str, NDArray[np.uint8], float]]  # camera, frame, stamp
    odometry: Odometry
    odom_stamp: float
    truth: str | None
    warning: str | None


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


def sim_step(
    world: World, command: Command, t0: float | None, clock: Callable[[], float],
    max_lag: float, images: bool = True, truth: bool = False,
) -> Outputs:  # fmt: skip
    """Step ``world`` under ``command`` and stamp what it delivered: ``t0`` re-anchored by
    ``anchor`` with the clock read after the step; frames at their capture stamps, the
    odometry and the truth at the step's end."""
    sim = world.step(command)
    t0, lag = anchor(t0, clock(), sim.time, max_lag)
    late = f"the simulation runs slower than real time ({lag:.2f} s behind)"
    return Outputs(
        t0=t0,
        images=[(n, img, t0 + sim.stamps[n]) for n, img in sim.images.items()] if images else [],
        odometry=sim.odometry,
        odom_stamp=t0 + sim.time,
        truth=json.dumps(truth_dict(world, t0 + sim.time)) if truth else None,
        warning=late if lag > 0 else None,
    )
