"""ROS 1 messages <-> the core's types (NumPy images, CameraModel, Command, Odometry).

Importing it activates rospy (``markerservo.ros1._rospy``): the message classes are ROS 1's
(genpy), never the venv's ROS 2 ones. Images are converted here with NumPy, not with Debian's cv_bridge,
which links Debian's own OpenCV and NumPy (1.24) and would load them beside the venv's;
the sensor_msgs/Image layout is the documented one and ``markerservo.ros.bags.image_to_bgr``
(pure, duck-typed, shared with the bag reader) decodes it with ``step`` and byte order.
ROS 1's field names differ from ROS 2's where it matters: CameraInfo ``K D R P`` (upper
case), Header ``stamp`` is a ``rospy.Time`` (``secs``, ``nsecs``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError
from markerservo.markers import ColorOrder
from markerservo.messages import Command, Odometry
from markerservo.ros import fields
from markerservo.ros.bags import compressed_to_bgr, image_to_bgr
from markerservo.ros1._rospy import require_rospy

rospy = require_rospy()  # ROS 1's messages (not the venv's ROS 2 ones) from here on

from geometry_msgs.msg import Pose, PoseArray, PoseStamped, Twist  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

Mat = NDArray[np.float64]


# --- stamps -----------------------------------------------------------------------------
def stamp_to_seconds(stamp: Any) -> float:
    """rospy.Time (secs, nsecs) -> float seconds."""
    return float(stamp.secs) + 1e-9 * float(stamp.nsecs)


def seconds_to_stamp(t: float) -> Any:
    if not (math.isfinite(t) and t >= 0):
        raise MarkerServoError(f"a ROS time stamp must be finite and >= 0 s, got {t}")
    ns = round(t * 1e9)
    return rospy.Time(ns // 1_000_000_000, ns % 1_000_000_000)


def make_header(frame_id: str = "", stamp: float | Any = None) -> Header:
    h = Header(frame_id=frame_id)
    if isinstance(stamp, float | int):
        h.stamp = seconds_to_stamp(float(stamp))
    elif stamp is not None:
        h.stamp = stamp
    return h


# --- images -----------------------------------------------------------------------------
def image_to_numpy(msg: Any) -> tuple[NDArray[Any], ColorOrder]:
    """sensor_msgs/Image (or CompressedImage) -> (BGR or gray array, colour order).

    MarkerServoError on an unknown encoding, a short ``step`` or truncated ``data``."""
    img = compressed_to_bgr(msg) if hasattr(msg, "format") else image_to_bgr(msg)
    return img, ("gray" if img.ndim == 2 else "bgr")


def numpy_to_image(img: NDArray[Any], header: Header | None = None) -> Image:
    """HxWx3 uint8 BGR (bgr8) or HxW uint8 (mono8) -> sensor_msgs/Image, no row padding."""
    a = np.ascontiguousarray(img)
    if a.dtype != np.uint8 or not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3)):
        raise MarkerServoError(f"expected a uint8 BGR or gray image, got {a.dtype} {a.shape}")
    msg = Image()
    if header is not None:
        msg.header = header
    msg.height, msg.width = int(a.shape[0]), int(a.shape[1])
    msg.encoding = "mono8" if a.ndim == 2 else "bgr8"
    msg.step = int(a.shape[1] * (1 if a.ndim == 2 else 3))
    msg.data = a.tobytes()
    return msg


# --- calibration ------------------------------------------------------------------------
def camera_info_to_model(msg: Any, use_rectified: bool = False) -> CameraModel:
    """sensor_msgs/CameraInfo (ROS 1: K, D, P) -> CameraModel, as ``ros.convert`` reads ROS
    2's (``fields.camera_model_of``)."""
    return fields.camera_model_of(
        msg, use_rectified, upper=True, calibrate="rosrun camera_calibration cameracalibrator.py"
    )


def model_to_camera_info(model: CameraModel, header: Header | None = None) -> CameraInfo:
    """CameraModel -> sensor_msgs/CameraInfo (R = I, P = [K | 0], a monocular camera)."""
    msg = fields.fill_camera_info(CameraInfo(), model, upper=True)
    if header is not None:
        msg.header = header
    return msg


# --- poses, commands, odometry ----------------------------------------------------------
def pose_to_msg(T: NDArray[Any]) -> Pose:
    """4x4 transform -> geometry_msgs/Pose; a non-finite one is refused."""
    return fields.fill_pose(Pose(), T)


def msg_to_pose(pose: Any) -> Mat:
    return fields.pose_of(pose)


def pose_stamped(T: NDArray[Any], header: Header) -> PoseStamped:
    return PoseStamped(header=header, pose=pose_to_msg(T))


def pose_array(transforms: list[Mat], header: Header) -> PoseArray:
    return PoseArray(header=header, poses=[pose_to_msg(T) for T in transforms])


def planar_pose(x: float, y: float, theta: float) -> Mat:
    """A floor pose (x, y, heading) as a 4x4 transform (z up)."""
    c, s = math.cos(theta), math.sin(theta)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = [x, y]
    return T


def command_to_twist(cmd: Command) -> Twist:
    """Command (base_link) -> Twist; a non-finite command is refused, never published."""
    return fields.fill_twist(Twist(), cmd)


def twist_to_command(msg: Any) -> Command:
    return fields.command_of(msg)


def odometry_from_msg(msg: Any) -> Odometry:
    """nav_msgs/Odometry -> planar Odometry (yaw from the quaternion)."""
    return fields.odometry_of(msg, stamp_to_seconds(msg.header.stamp))


def odometry_msg(odom: Odometry, header: Header, child_frame_id: str) -> Any:
    """Planar Odometry -> nav_msgs/Odometry (pose in odom, twist in base_link)."""
    from nav_msgs.msg import Odometry as OdometryMsg

    msg = OdometryMsg(header=header, child_frame_id=child_frame_id)
    msg.pose.pose = pose_to_msg(planar_pose(odom.x, odom.y, odom.theta))
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = float(odom.v), float(odom.vy)
    msg.twist.twist.angular.z = float(odom.w)
    return msg
