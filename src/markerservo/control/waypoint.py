"""Seed 002's waypoint follower and parking, as an explicit ROTATE / GO / PARK / DONE machine.

From the seed: the target in the robot frame is T_robot⁻¹ · T_target; α = arctan2(Δy, Δx);
"we wait until the robot fixes its angle until the error goes lower than 5 degrees, then let
it go straight forward": ω = k_α·α with v = 0 (k_α = 1); then v = k_p·ρ with ω = 0
(k_p = 0.8, ρ = √(Δx² + Δy²)); "if the error starts to increase again, we stop the robot's
forward speed and let it fix the orientation again ... the threshold ... is 15 degrees";
"the threshold to decide if the robot is reached the target is 0.045 meter"; parking: "we
stop the robot's linear x speed and only adjust angular z speed until the error goes lower
than 5 degrees", the error being the heading of the final target pose. Velocities are
clamped to 0.22 m/s and 2.84 rad/s "independently from the mode".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from markerservo.errors import MarkerServoError
from markerservo.messages import Command
from markerservo.pose import wrap_angle
from markerservo.robots import ROBOTS

ROTATE, GO, PARK, DONE = "ROTATE", "GO", "PARK", "DONE"
_BURGER = ROBOTS["turtlebot3_burger"].limits  # seed 002's robot


@dataclass(frozen=True)
class WaypointParams:
    k_alpha: float = 1.0
    k_p: float = 0.8
    align_tolerance: float = math.radians(5.0)  # ROTATE -> GO
    realign_threshold: float = math.radians(15.0)  # GO -> ROTATE
    reach_tolerance: float = 0.045  # m
    park_tolerance: float = math.radians(5.0)
    v_max: float = _BURGER.v_max  # the TurtleBot3 Burger's bounds (markerservo.robots)
    w_max: float = _BURGER.w_max

    def __post_init__(self) -> None:
        if not 0 < self.align_tolerance <= self.realign_threshold:
            raise MarkerServoError(
                "waypoint tolerances need 0 < align_tolerance <= realign_threshold "
                f"(got {self.align_tolerance}, {self.realign_threshold})"
            )
        if not (self.reach_tolerance > 0 and self.park_tolerance > 0):
            raise MarkerServoError("waypoint reach and park tolerances must be > 0")


def _clamp(x: float, lim: float) -> float:
    return max(-lim, min(lim, x))


class WaypointFollower:
    """Drive through ``waypoints`` (x, y in the odometry/world frame), then park at
    ``goal_heading`` (rad; None: finish at the last waypoint without parking)."""

    def __init__(
        self,
        waypoints: Sequence[tuple[float, float]],
        goal_heading: float | None = None,
        params: WaypointParams | None = None,
    ) -> None:
        pts = [(float(x), float(y)) for x, y in waypoints]
        if not pts:
            raise MarkerServoError("WaypointFollower needs at least one waypoint")
        if not all(math.isfinite(c) for pt in pts for c in pt):
            raise MarkerServoError("waypoints must be finite numbers")
        if goal_heading is not None and not math.isfinite(goal_heading):
            raise MarkerServoError(f"goal heading must be finite, got {goal_heading}")
        self.waypoints = pts
        self.goal_heading = goal_heading
        self.params = params or WaypointParams()
        self.reset()

    def reset(self) -> None:
        self.index = 0
        self.state = ROTATE
        self.transitions: list[tuple[float, str, str, str]] = []

    @property
    def done(self) -> bool:
        return self.state == DONE

    def _go(self, t: float, to: str, why: str) -> None:
        self.transitions.append((t, self.state, to, why))
        self.state = to

    def step(
        self, robot_pose: tuple[float, float, float], t: float = 0.0
    ) -> tuple[Command, dict[str, float]]:
        x, y, th = (float(v) for v in robot_pose)
        if not all(math.isfinite(v) for v in (x, y, th)):
            raise MarkerServoError(f"robot pose must be finite, got {robot_pose}")
        p = self.params
        rho = alpha = math.nan
        cmd = Command.stop()
        if self.state in (ROTATE, GO):
            gx, gy = self.waypoints[self.index]
            dx, dy = gx - x, gy - y
            # the waypoint in the robot frame (T_robot⁻¹ · T_target)
            c, s = math.cos(th), math.sin(th)
            bx, by = c * dx + s * dy, -s * dx + c * dy
            rho, alpha = math.hypot(bx, by), math.atan2(by, bx)
            if rho < p.reach_tolerance:
                last = self.index == len(self.waypoints) - 1
                if not last:
                    self.index += 1
                    self._go(t, ROTATE, f"waypoint {self.index - 1} reached ({rho:.3f} m)")
                    return self.step((x, y, th), t)
                if self.goal_heading is None:
                    self._go(t, DONE, f"final waypoint reached ({rho:.3f} m)")
                else:
                    self._go(t, PARK, f"final waypoint reached ({rho:.3f} m), parking")
            elif self.state == ROTATE and abs(alpha) < p.align_tolerance:
                self._go(t, GO, f"bearing error {math.degrees(alpha):.1f} deg < align tolerance")
            elif self.state == GO and abs(alpha) > p.realign_threshold:
                self._go(
                    t, ROTATE, f"bearing error {math.degrees(alpha):.1f} deg > realign threshold"
                )
            if self.state == ROTATE:
                cmd = Command(0.0, 0.0, _clamp(p.k_alpha * alpha, p.w_max))
            elif self.state == GO:
                cmd = Command(_clamp(p.k_p * rho, p.v_max), 0.0, 0.0)
        heading_err = alpha
        if self.state == PARK:
            assert self.goal_heading is not None
            heading_err = wrap_angle(self.goal_heading - th)
            fx, fy = self.waypoints[-1]
            rho = math.hypot(fx - x, fy - y)
            if abs(heading_err) < p.park_tolerance:
                self._go(t, DONE, f"parked, heading error {math.degrees(heading_err):.1f} deg")
                cmd = Command.stop()
            else:
                cmd = Command(0.0, 0.0, _clamp(p.k_alpha * heading_err, p.w_max))
        if self.state == DONE:
            cmd = Command.stop()
        telemetry = {
            "distance_error_m": rho,
            "heading_error_rad": heading_err,
            "waypoint_index": float(self.index),
            "waypoints_left": float(len(self.waypoints) - self.index - (self.state == DONE)),
        }
        return cmd, telemetry
