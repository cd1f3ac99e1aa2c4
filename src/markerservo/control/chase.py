"""Seed 000's chase P-law, eqs. (2)-(7), with its saturation, no-reverse and stop rules.

    x_R = t_z,  y_R = -t_x                      (2), (3)  -- in general x_R, y_R come from
                                                            T_base_marker = T_base_cam @ T_cam_marker
    e_θ = atan2(y_R, x_R)                       (4)
    e_d = x_R - d_desired                       (5)
    v   = k_lin · e_d                           (6)
    ω   = k_ang · e_θ                           (7)

"The logic should prevent the robot from reversing; if e_d < 0, set v = 0", "apply
saturation limits", and "stop automatically if the distance error and heading error are
within small thresholds (e.g. < 5 cm and < 10°)".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from markerservo.errors import MarkerServoError, ParameterError
from markerservo.messages import Command
from markerservo.robots import ROBOTS

_BURGER = ROBOTS["turtlebot3_burger"].limits  # seed 000's robot


@dataclass(frozen=True)
class ChaseParams:
    """Gains and thresholds of the chase law; every default is seed 000's.

    The seed gives no gains. ``k_lin = 0.5`` 1/s makes v saturate at the TurtleBot3's
    0.22 m/s only beyond 0.44 m of distance error and reach the goal without overshoot at a
    10 Hz camera (a time constant of 2 s, twenty frames). ``k_ang = 1.0`` 1/s turns a 10°
    error into 0.17 rad/s: fast enough to keep a laterally moving marker in a 60° field of
    view, slow enough that a one-frame delay (0.1 s) costs < 10 % phase.
    """

    k_lin: float = 0.5
    k_ang: float = 1.0
    d_desired: float = 0.2
    v_max: float = _BURGER.v_max  # the TurtleBot3 Burger's bounds (markerservo.robots)
    w_max: float = _BURGER.w_max
    stop_distance: float = 0.05
    stop_angle: float = math.radians(10.0)

    def __post_init__(self) -> None:
        for name in (
            "k_lin",
            "k_ang",
            "d_desired",
            "v_max",
            "w_max",
            "stop_distance",
            "stop_angle",
        ):
            val = getattr(self, name)
            if not (isinstance(val, int | float) and math.isfinite(val) and val >= 0):
                raise ParameterError(
                    f"chase parameter {name} must be a finite number >= 0, got {val!r}"
                )


@dataclass(frozen=True)
class ChaseOutput:
    command: Command
    e_d: float  # distance error (m), eq. (5)
    e_theta: float  # heading error (rad), eq. (4)
    at_goal: bool  # the seed's stop condition holds


def seed_robot_coordinates(t_cam_marker: Sequence[float] | NDArray[Any]) -> tuple[float, float]:
    """Eqs. (2)-(3) literally: x_R = t_z, y_R = -t_x (camera at the robot origin, forward)."""
    t = np.asarray(t_cam_marker, dtype=np.float64).reshape(-1)
    return float(t[2]), float(-t[0])


def _sat(x: float, limit: float) -> float:
    return max(-limit, min(limit, x))


def chase_command(
    target: NDArray[Any] | tuple[float, float], params: ChaseParams | None = None
) -> ChaseOutput:
    """One step of the chase law from ``T_base_marker`` (4x4) or ``(x_R, y_R)`` in metres.

    Raises MarkerServoError for a non-finite target: a NaN pose never becomes a command.
    """
    p = params or ChaseParams()
    arr = np.asarray(target, dtype=np.float64)
    if arr.shape == (4, 4):
        x_r, y_r = float(arr[0, 3]), float(arr[1, 3])
    elif arr.shape == (2,):
        x_r, y_r = float(arr[0]), float(arr[1])
    else:
        raise MarkerServoError(
            f"chase_command needs T_base_marker (4x4) or (x_R, y_R), got shape {arr.shape}"
        )
    if not (math.isfinite(x_r) and math.isfinite(y_r)):
        raise MarkerServoError(f"chase_command got a non-finite marker position ({x_r}, {y_r})")
    e_theta = math.atan2(y_r, x_r)  # (4)
    e_d = x_r - p.d_desired  # (5)
    if abs(e_d) < p.stop_distance and abs(e_theta) < p.stop_angle:
        return ChaseOutput(Command.stop(), e_d, e_theta, True)
    v = 0.0 if e_d < 0 else _sat(p.k_lin * e_d, p.v_max)  # (6), no reversing, saturation
    w = _sat(p.k_ang * e_theta, p.w_max)  # (7), saturation
    return ChaseOutput(Command(v, 0.0, w), e_d, e_theta, False)
