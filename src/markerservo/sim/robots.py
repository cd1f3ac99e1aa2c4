"""Robot models: limits the firmware enforces, footprints, bodies, and planar kinematics.

Differential drive (TurtleBot3 Burger, Thymio II): x' = v cos(theta), y' = v sin(theta),
theta' = w. Mecanum (RoboMaster EP): the body velocity (vx, vy, w) rotated into the world.
Commands are saturated per axis, then rate-limited by the acceleration limits, once per
physics tick, as a motor controller would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from markerservo.errors import MarkerServoError
from markerservo.messages import Command


@dataclass(frozen=True)
class RobotModel:
    """Limits (SI units) and geometry of one robot type.

    ``footprint_radius`` > 0: a circular footprint; otherwise the rectangle
    ``footprint_length`` x ``footprint_width`` centred ``body_offset`` ahead of base_link.
    """

    type: str
    holonomic: bool
    v_max: float
    w_max: float
    a_max: float
    alpha_max: float
    vy_max: float = 0.0
    ay_max: float = 0.0
    footprint_radius: float = 0.0
    footprint_length: float = 0.0
    footprint_width: float = 0.0
    body_size: tuple[float, float, float] = (0.1, 0.1, 0.1)  # length, width, height (m)
    body_offset: float = 0.0  # body centre ahead of base_link (m)
    body_color: tuple[int, int, int] = (60, 60, 60)  # BGR
    gripper: bool = False
    # Gripper jaws: a box ahead of base_link that an object's centre must be inside.
    jaw_x: tuple[float, float] = (0.0, 0.0)
    jaw_half_width: float = 0.0
    jaw_z: tuple[float, float] = (0.0, 0.0)
    gripper_time: float = 0.5  # s to close or open

    @property
    def circular(self) -> bool:
        return self.footprint_radius > 0

    def saturate(self, cmd: Command) -> tuple[float, float, float]:
        """Clamp each axis to its limit; a non-holonomic base ignores vy. NaN -> 0."""

        def clamp(x: float, lim: float) -> float:
            if not math.isfinite(x):
                return 0.0
            return max(-lim, min(lim, x))

        vy = clamp(cmd.vy, self.vy_max) if self.holonomic else 0.0
        return clamp(cmd.v, self.v_max), vy, clamp(cmd.w, self.w_max)

    def with_limits(self, overrides: dict[str, Any]) -> RobotModel:
        allowed = {"v_max", "w_max", "a_max", "alpha_max", "vy_max", "ay_max", "footprint_radius"}
        bad = set(overrides) - allowed
        if bad:
            raise MarkerServoError(
                f"unknown robot limit(s) {sorted(bad)}; allowed: {sorted(allowed)}"
            )
        vals = {k: float(v) for k, v in overrides.items()}
        for k, v in vals.items():
            if not (math.isfinite(v) and v > 0):
                raise MarkerServoError(f"robot limit {k} must be a positive number, got {v}")
        return replace(self, **vals)  # type: ignore[arg-type]


ROBOT_MODELS: dict[str, RobotModel] = {
    # ROBOTIS e-Manual: max 0.22 m/s, 2.84 rad/s; Nav2's footprint radius 0.105 m.
    "turtlebot3_burger": RobotModel(
        type="turtlebot3_burger",
        holonomic=False,
        v_max=0.22,
        w_max=2.84,
        a_max=1.0,
        alpha_max=5.0,
        footprint_radius=0.105,
        body_size=(0.138, 0.178, 0.192),
        body_offset=-0.032,
        body_color=(50, 50, 50),
    ),
    # DJI RoboMaster EP user manual: forward 3.5 m/s, lateral 2.8 m/s, 600 deg/s.
    "robomaster_ep": RobotModel(
        type="robomaster_ep",
        holonomic=True,
        v_max=3.5,
        vy_max=2.8,
        w_max=math.radians(600.0),
        a_max=2.0,
        ay_max=2.0,
        alpha_max=10.0,
        footprint_length=0.32,
        footprint_width=0.24,
        body_size=(0.32, 0.24, 0.27),
        body_color=(45, 45, 45),
        gripper=True,
        jaw_x=(0.17, 0.27),
        jaw_half_width=0.045,
        jaw_z=(0.0, 0.45),
    ),
    # Thymio II: about 0.14 m/s in practice (20 cm/s nominal); a scripted path follower.
    "thymio": RobotModel(
        type="thymio",
        holonomic=False,
        v_max=0.14,
        w_max=3.0,
        a_max=0.5,
        alpha_max=6.0,
        footprint_radius=0.08,
        body_size=(0.11, 0.112, 0.053),
        body_color=(235, 235, 235),
    ),
}


def robot_model(type_name: str) -> RobotModel:
    model = ROBOT_MODELS.get(type_name)
    if model is None:
        raise MarkerServoError(
            f"unknown robot type {type_name!r}; valid types: {', '.join(sorted(ROBOT_MODELS))}"
        )
    return model


def rate_limit(current: float, target: float, max_rate: float, dt: float) -> float:
    step = max_rate * dt
    return current + max(-step, min(step, target - current))


def integrate(
    x: float, y: float, th: float, v: float, vy: float, w: float, dt: float
) -> tuple[float, float, float]:
    """Exact integration of constant body velocity over dt (arc for diff drive)."""
    if abs(w) < 1e-9:
        c, s = math.cos(th), math.sin(th)
        return x + (v * c - vy * s) * dt, y + (v * s + vy * c) * dt, th
    th2 = th + w * dt
    # integral of R(theta(t)) [v, vy] dt
    sx = (math.sin(th2) - math.sin(th)) / w
    cx = (math.cos(th) - math.cos(th2)) / w
    dx = v * sx - vy * cx
    dy = v * cx + vy * sx
    return x + dx, y + dy, math.atan2(math.sin(th2), math.cos(th2))
