"""The one limits stage every command passes through before it reaches a robot.

Saturation per axis (seed 002: "if v > 0.22: v = 0.22 ... if w > 2.84: w = 2.84", applied
"just before publishing the velocities independently from the mode"), acceleration limits
against the previously sent command, and a guard that turns any NaN or inf into a stop
(DESIGN.md: a robot is never sent a NaN, an unbounded or a stale command).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from markerservo.errors import MarkerServoError
from markerservo.messages import Command


@dataclass(frozen=True)
class RobotLimits:
    """Velocity (m/s, rad/s) and acceleration (m/s², rad/s²) bounds of a robot base.

    ``vy_max`` is 0 for a differential-drive robot; ``holonomic`` says whether the base can
    move sideways at all (a non-holonomic base always gets ``vy = 0``).
    """

    v_max: float
    vy_max: float
    w_max: float
    a_max: float
    ay_max: float
    alpha_max: float
    holonomic: bool
    name: str = ""

    def __post_init__(self) -> None:
        for field_name in ("v_max", "vy_max", "w_max", "a_max", "ay_max", "alpha_max"):
            val = getattr(self, field_name)
            if not (isinstance(val, int | float) and not math.isnan(val) and val >= 0):
                raise MarkerServoError(
                    f"robot limit {field_name} must be a number >= 0 (inf = unlimited), got {val!r}"
                )


# TurtleBot3 Burger: 0.22 m/s and 2.84 rad/s (seed 002, ROBOTIS e-manual). Accelerations are
# the TurtleBot3 Nav2 controller defaults (acc_lim_x 2.5, acc_lim_theta 3.2).
TURTLEBOT3_BURGER = RobotLimits(
    v_max=0.22,
    vy_max=0.0,
    w_max=2.84,
    a_max=2.5,
    ay_max=0.0,
    alpha_max=3.2,
    holonomic=False,
    name="turtlebot3_burger",
)

# RoboMaster EP (seed 001), mecanum: DJI's spec gives 3.5 m/s forward, 2.8 m/s sideways and
# 600 deg/s; visual servoing near boxes wants far less, so these are conservative servo limits
# (documented choice, not hardware maxima): 0.5 m/s, 0.5 m/s, 1.5 rad/s, 1 m/s², 2 rad/s².
ROBOMASTER_EP = RobotLimits(
    v_max=0.5,
    vy_max=0.5,
    w_max=1.5,
    a_max=1.0,
    ay_max=1.0,
    alpha_max=2.0,
    holonomic=True,
    name="robomaster_ep",
)

# Thymio II (seed 001's leader robot): ~0.14 m/s in practice (20 cm/s nominal), as the sim.
THYMIO = RobotLimits(
    v_max=0.14,
    vy_max=0.0,
    w_max=3.0,
    a_max=0.5,
    ay_max=0.0,
    alpha_max=6.0,
    holonomic=False,
    name="thymio",
)

_PRESETS: dict[str, RobotLimits] = {
    "turtlebot3": TURTLEBOT3_BURGER,
    "turtlebot3_burger": TURTLEBOT3_BURGER,
    "burger": TURTLEBOT3_BURGER,
    "robomaster": ROBOMASTER_EP,
    "robomaster_ep": ROBOMASTER_EP,
    "thymio": THYMIO,
}


def limits_for(robot_type: str) -> RobotLimits:
    """Preset limits by robot name ('turtlebot3', 'robomaster_ep', ...; case and '-' ignored)."""
    key = robot_type.strip().lower().replace("-", "_").replace(" ", "_")
    if key not in _PRESETS:
        raise MarkerServoError(
            f"no velocity limits known for robot type {robot_type!r}; "
            f"use one of {sorted(set(_PRESETS))}"
        )
    return _PRESETS[key]


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _ramp(prev: float, target: float, rate: float, dt: float) -> float:
    """Move from ``prev`` towards ``target`` by at most ``rate·dt`` (rate inf: no limit)."""
    if math.isinf(rate):
        return target
    step = rate * dt
    return _clamp(target, prev - step, prev + step)


def saturate(cmd: Command, limits: RobotLimits) -> Command:
    """Clamp each axis to its velocity bound (seed 002); vy = 0 on a non-holonomic base."""
    vy_max = limits.vy_max if limits.holonomic else 0.0
    return replace(
        cmd,
        v=_clamp(cmd.v, -limits.v_max, limits.v_max),
        vy=_clamp(cmd.vy, -vy_max, vy_max),
        w=_clamp(cmd.w, -limits.w_max, limits.w_max),
    )


class Limiter:
    """Stateful last stage: saturation, acceleration limits and the NaN/inf guard.

    ``apply(cmd, dt)`` returns what may be sent now; the previous output is remembered so
    that each axis changes by at most ``a·dt``. A non-finite command (or dt) is turned into
    an immediate stop: stopping is the safe reaction and must not wait for a ramp. The
    gripper request is passed through unchanged (a stop keeps it too).
    """

    def __init__(self, limits: RobotLimits) -> None:
        self.limits = limits
        self._prev = Command.stop()
        self.guard_trips = 0  # how many commands the NaN guard replaced (for metrics)

    def reset(self) -> None:
        self._prev = Command.stop()
        self.guard_trips = 0

    @property
    def previous(self) -> Command:
        return self._prev

    def apply(self, cmd: Command, dt: float) -> Command:
        if not cmd.is_finite() or not math.isfinite(dt):
            self.guard_trips += 1
            self._prev = Command.stop()
            return Command.stop(cmd.gripper)
        if dt < 0:
            raise MarkerServoError(
                f"Limiter.apply needs dt >= 0 (time must not run back), got {dt}"
            )
        out = saturate(cmd, self.limits)
        lim = self.limits
        p = self._prev
        out = replace(
            out,
            v=_ramp(p.v, out.v, lim.a_max, dt),
            vy=_ramp(p.vy, out.vy, lim.ay_max, dt),
            w=_ramp(p.w, out.w, lim.alpha_max, dt),
        )
        self._prev = replace(out, gripper=None)
        return out
