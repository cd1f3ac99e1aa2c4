"""Message fields both ROS generations share, duck-typed: ROS 1's ``geometry_msgs/Pose``,
``Twist`` and ``nav_msgs/Odometry`` have the fields ROS 2's have, so one function reads or
fills either. ``sensor_msgs/CameraInfo`` differs only in the matrices' case (ROS 1's K, D,
R, P are ROS 2's k, d, r, p): its functions take ``upper`` for ROS 1. No message package is imported here (the two generations' packages have the
same names and cannot both be imported); ``ros.convert`` and ``ros1.convert`` build the
messages and hand them over.
"""

from __future__ import annotations

import math
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from markerservo.camera import CameraModel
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


# --- camera info ------------------------------------------------------------------------
def _check_matrix(M: Mat, label: str, calibrate: str) -> None:
    if not np.all(np.isfinite(M)):
        raise MarkerServoError(
            f"CameraInfo {label} contains NaN or inf: {M.round(3).tolist()}; "
            "the camera driver publishes a broken calibration"
        )
    if not np.any(M):
        raise MarkerServoError(
            f"CameraInfo {label} is all zeros: the camera is not calibrated. Calibrate it "
            f"({calibrate}, or `markerservo camera calibrate`) "
            "or give the node a camera_file parameter"
        )


def _matrix(name: str, upper: bool) -> str:
    return name.upper() if upper else name.lower()


def camera_model_of(
    info: Any, use_rectified: bool = False, upper: bool = False,
    calibrate: str = "the camera_calibration package's cameracalibrator",
) -> CameraModel:  # fmt: skip
    """sensor_msgs/CameraInfo -> CameraModel (``upper``: ROS 1's K, D, P).

    Raw input (``use_rectified=False``): K with D and ``distortion_model`` (plumb_bob,
    rational_polynomial -> 8-coefficient plumb_bob, equidistant -> fisheye). Rectified input
    (``image_rect``): P[:3,:3] with zero distortion. Binning and ROI are applied as
    image_geometry does (principal point shifted by the ROI offset, then all divided by the
    binning). An all-zero or non-finite K (or P), or a non-finite D, raises
    MarkerServoError; ``calibrate`` names the tool that would calibrate the camera.
    """
    if use_rectified:
        Pm = np.asarray(getattr(info, _matrix("p", upper)), dtype=np.float64).reshape(3, 4)
        _check_matrix(Pm, "P (rectified projection)", calibrate)
        K = Pm[:, :3].copy()
        dist = np.zeros(5)
        model = "plumb_bob"
    else:
        K = np.asarray(getattr(info, _matrix("k", upper)), dtype=np.float64).reshape(3, 3).copy()
        _check_matrix(K, "K", calibrate)
        d = np.asarray(getattr(info, _matrix("d", upper)), dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(d)):
            raise MarkerServoError(f"CameraInfo D is not finite: {d.tolist()}")
        dm = str(info.distortion_model).strip().lower()
        if dm in ("plumb_bob", "") or (dm == "rational_polynomial" and d.size <= 5):
            model, n = "plumb_bob", 5
        elif dm == "rational_polynomial":
            model, n = "plumb_bob", 8
        elif dm in ("equidistant", "fisheye"):
            model, n = "fisheye", 4
        else:
            raise MarkerServoError(
                f"unsupported CameraInfo distortion_model {info.distortion_model!r}; "
                "use plumb_bob, rational_polynomial or equidistant, or set use_rectified "
                "on a rectified image"
            )
        if d.size > n and np.any(d[n:]):
            raise MarkerServoError(
                f"{dm or 'plumb_bob'} takes {n} coefficients but D has {d.size} "
                f"with non-zero extras {d[n:].tolist()}"
            )
        dist = np.zeros(n)
        dist[: min(n, d.size)] = d[:n]
    width, height = int(info.width), int(info.height)
    bx, by = max(1, int(info.binning_x)), max(1, int(info.binning_y))
    roi = info.roi
    if int(roi.width) > 0 and int(roi.height) > 0 and (roi.width, roi.height) != (width, height):
        K[0, 2] -= float(roi.x_offset)
        K[1, 2] -= float(roi.y_offset)
        width, height = int(roi.width), int(roi.height)
    if bx > 1 or by > 1:
        K[0, :] /= bx
        K[1, :] /= by
        width, height = width // bx, height // by
    return CameraModel(
        K=K, dist=dist, width=width or None, height=height or None,
        model=model,  # type: ignore[arg-type]
        name=str(info.header.frame_id),
    )  # fmt: skip


def fill_camera_info(info: M, model: CameraModel, upper: bool = False) -> M:
    """``info`` (a CameraInfo; ``upper``: ROS 1's) set from ``model``: R = I and P = [K | 0],
    as a monocular camera."""
    msg: Any = info
    msg.width, msg.height = int(model.width or 0), int(model.height or 0)
    if model.model == "fisheye":
        msg.distortion_model, d = "equidistant", model.dist
    elif model.dist.size == 8:
        msg.distortion_model, d = "rational_polynomial", model.dist
    else:
        msg.distortion_model, d = "plumb_bob", np.pad(model.dist, (0, 5 - model.dist.size))
    for name, values in (("k", model.K), ("d", d), ("r", np.eye(3)),
                         ("p", np.hstack([model.K, np.zeros((3, 1))]))):  # fmt: skip
        setattr(msg, _matrix(name, upper), [float(x) for x in np.ravel(values)])
    return info
