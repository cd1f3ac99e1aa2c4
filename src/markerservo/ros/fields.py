"""Message fields both ROS generations share, duck-typed: ROS 1's ``geometry_msgs/Pose``,
``Twist`` and ``nav_msgs/Odometry`` have the fields ROS 2's have, so one function reads or
fills either. No message package is imported here (the two generations' packages have the
same names and cannot both be imported); ``ros.convert`` and ``ros1.convert`` build the
messages and hand them over.
"""

from __future__ import annotations

import math
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from markerservo.errors import MarkerServoError
from markerservo.messages import Command, Odometry

Mat = NDArray[np.float64]
M = TypeVar("M")


def check_transform(T: NDArray[Any]) -> Mat:
    """A finite 4x4 transform as float64, else a MarkerServoError."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise MarkerServoError(f"a pose must be a finite 4x4 transform, got {T.shape} {T}")
    return T


def fill_pose(p: M, T: NDArray[Any]) -> M:
    """``p`` (a Pose) set to the 4x4 transform ``T`` (quaternion x, y, z, w from scipy)."""
    T = check_transform(T)
    x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
    pose: Any = p
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in T[:3, 3])
    pose.orientation.x, pose.orientation.y = float(x), float(y)
    pose.orientation.z, pose.orientation.w = float(z), float(w)
    return p


def pose_of(pose: Any) -> Mat:
    """A Pose -> 4x4 transform (the quaternion is normalised; zero or NaN is an error)."""
    q = np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w])
    n = float(np.linalg.norm(q))
    if not (math.isfinite(n) and n > 1e-9):
        raise MarkerServoError(f"pose orientation is not a valid quaternion: {q.tolist()}")
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(q / n).as_matrix()
    T[:3, 3] = [pose.position.x, pose.position.y, pose.position.z]
    return check_transform(T)


def fill_twist(t: M, cmd: Command) -> M:
    """``t`` (a Twist) set to ``cmd`` (base_link, REP-103); a non-finite command is refused,
    never published."""
    if not cmd.is_finite():
        raise MarkerServoError(f"refusing to publish a non-finite command {cmd}")
    tw: Any = t
    tw.linear.x, tw.linear.y, tw.angular.z = float(cmd.v), float(cmd.vy), float(cmd.w)
    return t


def command_of(msg: Any) -> Command:
    """A Twist -> Command (linear.x, linear.y, angular.z); NaN is an error."""
    cmd = Command(float(msg.linear.x), float(msg.linear.y), float(msg.angular.z))
    if not cmd.is_finite():
        raise MarkerServoError(f"received a non-finite Twist ({cmd.v}, {cmd.vy}, {cmd.w})")
    return cmd


def odometry_of(msg: Any, stamp: float) -> Odometry:
    """A nav_msgs/Odometry -> planar Odometry (yaw from the quaternion, body-frame twist);
    a non-finite pose or twist is an error."""
    T = pose_of(msg.pose.pose)
    tw = msg.twist.twist
    odom = Odometry(
        x=float(T[0, 3]), y=float(T[1, 3]), theta=math.atan2(float(T[1, 0]), float(T[0, 0])),
        v=float(tw.linear.x), vy=float(tw.linear.y), w=float(tw.angular.z), stamp=stamp,
    )  # fmt: skip
    if not all(math.isfinite(v) for v in (odom.v, odom.vy, odom.w)):
        raise MarkerServoError(
            f"odometry twist is not finite: ({odom.v}, {odom.vy}, {odom.w})"
        )
    return odom
