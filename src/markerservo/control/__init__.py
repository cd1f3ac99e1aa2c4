"""Control laws (pure functions and small stateful objects; no I/O, no time, no ROS).

* ``chase``: seed 000's P-law, eqs. (2)-(7).
* ``pbvs``: position-based servoing of a camera or tool frame to a goal relative to a marker.
* ``ibvs``: point-feature IBVS (interaction matrix, law, gains, projection to a base).
* ``ibvs_scenarios``: ViSP and RVC3 canonical IBVS runs for peer comparison.
* ``waypoint``: seed 002's rotate / go / park follower.
* ``limits``: the one limits stage (saturation, acceleration, NaN guard).
"""

from markerservo.control.chase import ChaseOutput, ChaseParams, chase_command
from markerservo.control.limits import (
    ROBOMASTER_EP,
    TURTLEBOT3_BURGER,
    Limiter,
    RobotLimits,
    limits_for,
)
from markerservo.control.waypoint import WaypointFollower, WaypointParams

__all__ = [
    "ROBOMASTER_EP",
    "TURTLEBOT3_BURGER",
    "ChaseOutput",
    "ChaseParams",
    "Limiter",
    "RobotLimits",
    "WaypointFollower",
    "WaypointParams",
    "chase_command",
    "limits_for",
]
