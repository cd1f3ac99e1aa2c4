"""The one limits stage every command passes through before it reaches a robot.

Saturation per axis (seed 002: "if v > 0.22: v = 0.22 ... if w > 2.84: w = 2.84", applied
"just before publishing the velocities independently from the mode"), acceleration limits
against the previously sent command, and a guard that turns any NaN or inf into a stop
(docs/design.md: a robot is never sent a NaN, an unbounded or a stale command).
"""

from __future__ import annotations

import math
from dataclasses import replace

from markerservo.errors import MarkerServoError
from markerservo.messages import Command
from markerservo.robots import ROBOTS, RobotLimits, canonical_type, robot_names

__all__ = [
    "ROBOMASTER_EP",
    "THYMIO",
    "TURTLEBOT3_BURGER",
    "Limiter",
    "RobotLimits",
    "limits_for",
    "saturate",
]


# The limits themselves live in ``markerservo.robots`` (one source per robot): TurtleBot3
# Burger 0.22 m/s and 2.84 rad/s (seed 002, ROBOTIS e-Manual) with the TurtleBot3 Nav2
# accelerations; RoboMaster EP conservative servo limits (seed 001; DJI's hardware maxima
# are 3.5 m/s, 2.8 m/s, 600 deg/s); Thymio II as the simulator's.
TURTLEBOT3_BURGER = ROBOTS["turtlebot3_burger"].limits
ROBOMASTER_EP = ROBOTS["robomaster_ep"].limits
THYMIO = ROBOTS["thymio"].limits


def limits_for(robot_type: str) -> RobotLimits:
    """The servo limits of a robot (``ROBOTS[type].limits``) by name ('turtlebot3',
    'robomaster_ep', ...; case and '-' ignored), looked up in the registry at each call."""
    key = canonical_type(robot_type)
    if key is None:
        raise MarkerServoError(
            f"no velocity limits known for robot type {robot_type!r}; use one of {robot_names()}"
        )
    return ROBOTS[key].limits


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
