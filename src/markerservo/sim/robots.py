"""Robot models: limits the firmware enforces, footprints, bodies, and planar kinematics.

The figures come from ``markerservo.robots.ROBOTS`` (``RobotSpec.firmware``, ``footprint``,
``body``, ``gripper``); ``robot_model(type)`` flattens a spec into the ``RobotModel`` the
physics reads, at the time a world is built.

Differential drive (TurtleBot3 Burger, Thymio II): x' = v cos(theta), y' = v sin(theta),
theta' = w. Mecanum (RoboMaster EP): the body velocity (vx, vy, w) rotated into the world.
Commands are saturated per axis, then rate-limited by the acceleration limits, once per
physics tick, as a motor controller would.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, replace
from typing import Any

from markerservo.errors import MarkerServoError
from markerservo.messages import Command
from markerservo.robots import ROBOTS, RobotSpec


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
    body_shape: str = "box"  # "prism" (octagonal) or "box"
    body_color: tuple[int, int, int] = (60, 60, 60)  # BGR
    gripper: bool = False
    # Gripper jaws: a box ahead of base_link that an object's centre must be inside.
    jaw_x: tuple[float, float] = (0.0, 0.0)
    jaw_half_width: float = 0.0
    jaw_z: tuple[float, float] = (0.0, 0.0)
    gripper_time: float = 0.5  # s to close or open

    @classmethod
    def from_spec(cls, spec: RobotSpec) -> RobotModel:
        """The simulator's model of a registry entry (firmware limits, not the servo's)."""
        fw, fp, body, g = spec.firmware, spec.footprint, spec.body, spec.gripper
        jaws: dict[str, Any] = {}
        if g is not None:
            jaws = {
                "gripper": True,
                "jaw_x": g.jaw_x,
                "jaw_half_width": g.jaw_half_width,
                "jaw_z": g.jaw_z,
                "gripper_time": g.close_time,
            }
        return cls(
            type=spec.type,
            holonomic=fw.holonomic,
            v_max=fw.v_max,
            w_max=fw.w_max,
            a_max=fw.a_max,
            alpha_max=fw.alpha_max,
            vy_max=fw.vy_max,
            ay_max=fw.ay_max,
            footprint_radius=fp.radius,
            footprint_length=0.0 if fp.circular else fp.length,
            footprint_width=0.0 if fp.circular else fp.width,
            body_size=body.size,
            body_offset=body.offset,
            body_shape=body.shape,
            body_color=body.color,
            **jaws,
        )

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

    def with_limits(self, overrides: Mapping[str, Any]) -> RobotModel:
        """This model with some of ``LIMIT_NAMES`` replaced (each a positive number)."""
        bad = sorted(str(k) for k in set(overrides) - LIMIT_NAMES)
        if bad:
            raise MarkerServoError(f"unknown robot limit(s) {bad}; allowed: {sorted(LIMIT_NAMES)}")
        vals: dict[str, float] = {}
        for k, v in overrides.items():
            ok = not isinstance(v, bool) and isinstance(v, int | float)
            try:
                x = float(v) if ok else math.nan
            except OverflowError:  # an integer too large for a float
                x = math.nan
            if not (math.isfinite(x) and x > 0):
                raise MarkerServoError(f"robot limit {k} must be a positive number, got {v!r:.80}")
            vals[str(k)] = x
        return replace(self, **vals)  # type: ignore[arg-type]


# The limits a scene (``robots.NAME.limits``) may set on a robot type's model.
LIMIT_NAMES = frozenset(
    {"v_max", "w_max", "a_max", "alpha_max", "vy_max", "ay_max", "footprint_radius"}
)


class _Models(Mapping[str, RobotModel]):
    """``ROBOT_MODELS[type]``: the model of each registry entry, built on each lookup (so
    it always reflects ``markerservo.robots.ROBOTS``)."""

    def __getitem__(self, type_name: str) -> RobotModel:
        return RobotModel.from_spec(ROBOTS[type_name])

    def __iter__(self) -> Iterator[str]:
        return iter(ROBOTS)

    def __len__(self) -> int:
        return len(ROBOTS)


ROBOT_MODELS: Mapping[str, RobotModel] = _Models()


def robot_model(type_name: str) -> RobotModel:
    spec = ROBOTS.get(type_name)
    if spec is None:
        raise MarkerServoError(
            f"unknown robot type {type_name!r}; valid types: {', '.join(sorted(ROBOTS))}"
        )
    return RobotModel.from_spec(spec)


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
