"""Pure conversions between ROS 2 messages and the core's types (NumPy, CameraModel, Command).

No node is needed: ROS message classes are plain Python objects, so every function here is
unit-tested without DDS. A malformed message (wrong ``step``, truncated ``data``, unknown
encoding, uncalibrated K) raises MarkerServoError saying what was wrong; the nodes catch it,
log it (throttled) and keep running. Hand-written rather than cv_bridge because cv_bridge
has no PyPI wheel and drags in Boost; the byte layout is the documented sensor_msgs/Image one.
"""

from __future__ import annotations

import array
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError
from markerservo.markers import ColorOrder
from markerservo.messages import Command, Odometry
from markerservo.ros import fields
from markerservo.ros._rclpy import missing_ros_error

try:
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Pose, PoseArray, PoseStamped, TransformStamped, Twist
    from sensor_msgs.msg import CameraInfo, CompressedImage, Image
    from std_msgs.msg import ColorRGBA, Header
    from visualization_msgs.msg import Marker, MarkerArray
except ImportError as _exc:  # pragma: no cover - exercised only without the ros extra
    raise missing_ros_error(_exc) from _exc

Mat = NDArray[np.float64]


@dataclass(frozen=True)
class Encoding:
    """Layout of one sensor_msgs/Image encoding: channels, dtype and how to read colours."""

    channels: int
    dtype: type[np.generic]
    color: ColorOrder


# sensor_msgs/image_encodings.hpp names; 8UC1/8UC3 follow OpenCV's (BGR) channel order.
ENCODINGS: dict[str, Encoding] = {
    "rgb8": Encoding(3, np.uint8, "rgb"),
    "bgr8": Encoding(3, np.uint8, "bgr"),
    "rgba8": Encoding(4, np.uint8, "rgba"),
    "bgra8": Encoding(4, np.uint8, "bgra"),
    "mono8": Encoding(1, np.uint8, "gray"),
    "8UC1": Encoding(1, np.uint8, "gray"),
    "8UC3": Encoding(3, np.uint8, "bgr"),
    "8UC4": Encoding(4, np.uint8, "bgra"),
    "mono16": Encoding(1, np.uint16, "gray"),
    "16UC1": Encoding(1, np.uint16, "gray"),
}


def _encoding(name: str) -> Encoding:
    enc = ENCODINGS.get(name) or ENCODINGS.get(name.lower())
    if enc is None:
        raise MarkerServoError(
            f"unsupported image encoding {name!r}; use one of {', '.join(ENCODINGS)} "
            "(or publish a CompressedImage)"
        )
    return enc


def _bytes_of(data: Any) -> NDArray[np.uint8]:
    """A message's uint8[] field as a flat uint8 array (array.array, bytes or a list)."""
    try:
        return np.frombuffer(memoryview(data).cast("B"), dtype=np.uint8)
    except TypeError:
        return np.asarray(data, dtype=np.uint8).reshape(-1)


# --- stamps -----------------------------------------------------------------------------
def stamp_to_seconds(stamp: Any) -> float:
    """builtin_interfaces/Time -> float seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def seconds_to_stamp(t: float) -> Time:
    """Float seconds (>= 0) -> builtin_interfaces/Time, nanoseconds rounded."""
    if not (math.isfinite(t) and t >= 0):
        raise MarkerServoError(f"a ROS time stamp must be finite and >= 0 s, got {t}")
    ns = round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def make_header(frame_id: str = "", stamp: float | Time | None = None) -> Header:
    """A std_msgs/Header from a frame id and float seconds or a Time."""
    h = Header(frame_id=frame_id)
    if isinstance(stamp, float | int):
        h.stamp = seconds_to_stamp(float(stamp))
    elif stamp is not None:
        h.stamp = stamp
    return h


# --- images -----------------------------------------------------------------------------
def image_to_numpy(msg: Any) -> tuple[NDArray[Any], ColorOrder]:
    """sensor_msgs/Image -> (HxW or HxWxC array, colour order for ``Detector.detect``).

    Honours ``step`` (row padding) and ``is_bigendian``; the result is a C-contiguous copy
    in native byte order. Raises MarkerServoError on an unknown encoding, a ``step`` shorter
    than a row, or ``data`` whose length is not ``step * height``.
    """
    enc = _encoding(str(msg.encoding))
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h <= 0 or w <= 0:
        raise MarkerServoError(f"image has no pixels ({w}x{h})")
    itemsize = np.dtype(enc.dtype).itemsize
    row = w * enc.channels * itemsize
    if step < row:
        raise MarkerServoError(
            f"image step {step} is smaller than one row ({w} px x {enc.channels} ch x "
            f"{itemsize} B = {row} B) for {msg.encoding} {w}x{h}; the publisher set a wrong step"
        )
    if step % itemsize:
        raise MarkerServoError(f"image step {step} is not a multiple of {itemsize} bytes")
    buf = _bytes_of(msg.data)
    if buf.size != step * h:
        raise MarkerServoError(
            f"image data is {buf.size} bytes but step x height = {step} x {h} = {step * h}; "
            "the message is truncated or its step/height are wrong"
        )
    dtype = np.dtype(enc.dtype)
    if itemsize > 1:
        dtype = dtype.newbyteorder(">" if msg.is_bigendian else "<")
    rows = buf.reshape(h, step)[:, :row]
    img = np.ascontiguousarray(rows).view(dtype).reshape(h, w, enc.channels)
    img = img.astype(enc.dtype, copy=False)  # native byte order
    if enc.channels == 1:
        img = img[:, :, 0]
    return np.ascontiguousarray(img), enc.color


def numpy_to_image(array_: NDArray[Any], encoding: str, header: Any = None) -> Image:
    """HxW / HxWxC array -> sensor_msgs/Image (native byte order, no row padding)."""
    enc = _encoding(encoding)
    img = np.asarray(array_)
    if img.ndim == 3 and img.shape[2] == 1 and enc.channels == 1:
        img = img[:, :, 0]
    expected = (enc.channels == 1 and img.ndim == 2) or (
        enc.channels > 1 and img.ndim == 3 and img.shape[2] == enc.channels
    )
    if not expected:
        raise MarkerServoError(
            f"an array of shape {img.shape} cannot be published as {encoding} "
            f"({enc.channels} channel(s))"
        )
    if img.dtype != enc.dtype:
        raise MarkerServoError(
            f"{encoding} needs dtype {np.dtype(enc.dtype).name}, got {img.dtype.name}"
        )
    img = np.ascontiguousarray(img)
    msg = Image()
    if header is not None:
        msg.header = header
    msg.height, msg.width = int(img.shape[0]), int(img.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = int(img.dtype.itemsize > 1 and sys.byteorder == "big")
    msg.step = int(img.shape[1] * enc.channels * img.dtype.itemsize)
    msg.data = array.array("B", img.tobytes())
    return msg


def compressed_to_numpy(msg: Any) -> tuple[NDArray[Any], ColorOrder]:
    """sensor_msgs/CompressedImage (jpeg/png) -> (array, colour order) via cv2.imdecode."""
    fmt = str(msg.format).lower()
    if "compresseddepth" in fmt:
        raise MarkerServoError(
            f"CompressedImage format {msg.format!r} is a depth image; markers need intensity images"
        )
    buf = _bytes_of(msg.data)
    if buf.size == 0:
        raise MarkerServoError("CompressedImage has no data")
    img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise MarkerServoError(
            f"cannot decode CompressedImage (format {msg.format!r}, {buf.size} bytes); "
            "it is truncated or not jpeg/png"
        )
    if img.ndim == 2:
        return img, "gray"
    return img, ("bgra" if img.shape[2] == 4 else "bgr")


def numpy_to_compressed(
    array_: NDArray[Any],
    fmt: str = "jpeg",
    header: Any = None,
    color: ColorOrder = "bgr",
    quality: int = 90,
) -> CompressedImage:
    """Array -> sensor_msgs/CompressedImage; ``format`` in image_transport's style.

    jpeg keeps gray or 3 channels (alpha is dropped); png keeps 1, 3 or 4 channels and 16 bit.
    """
    fmt = fmt.lower().replace("jpg", "jpeg")
    if fmt not in ("jpeg", "png"):
        raise MarkerServoError(f"compressed format must be 'jpeg' or 'png', got {fmt!r}")
    img = np.asarray(array_)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim == 3:
        codes = {
            ("rgb", 3): cv2.COLOR_RGB2BGR,
            ("rgba", 4): cv2.COLOR_RGBA2BGRA,
        }
        code = codes.get((color, img.shape[2]))
        if code is not None:
            img = cv2.cvtColor(img, code)
        if fmt == "jpeg" and img.shape[2] == 4:
            img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    if img.dtype == np.uint16 and fmt == "jpeg":
        raise MarkerServoError("16-bit images need fmt='png' (jpeg is 8 bit)")
    if img.ndim == 2:
        src = "mono16" if img.dtype == np.uint16 else "mono8"
    else:
        src = "bgra8" if img.shape[2] == 4 else "bgr8"
    ext, params = (
        (".jpg", [cv2.IMWRITE_JPEG_QUALITY, int(quality)]) if fmt == "jpeg" else (".png", [])
    )
    ok, buf = cv2.imencode(ext, img, params)
    if not ok:
        raise MarkerServoError(f"cv2 could not encode a {img.shape} {img.dtype} image as {fmt}")
    msg = CompressedImage()
    if header is not None:
        msg.header = header
    msg.format = f"{src}; {fmt} compressed {src}"
    msg.data = array.array("B", buf.tobytes())
    return msg


# --- camera info ------------------------------------------------------------------------
def camera_info_to_model(msg: Any, use_rectified: bool = False) -> CameraModel:
    """sensor_msgs/CameraInfo -> CameraModel (``fields.camera_model_of``: distortion models,
    rectified input, binning and ROI as image_geometry applies them)."""
    return fields.camera_model_of(
        msg, use_rectified, calibrate="ros2 run camera_calibration cameracalibrator"
    )


def model_to_camera_info(model: CameraModel, header: Any = None) -> CameraInfo:
    """CameraModel -> sensor_msgs/CameraInfo (R = I, P = [K | 0], as a monocular camera)."""
    msg = fields.fill_camera_info(CameraInfo(), model)
    if header is not None:
        msg.header = header
    return msg


# --- poses ------------------------------------------------------------------------------
def pose_to_msg(T: NDArray[Any]) -> Pose:
    """4x4 transform -> geometry_msgs/Pose (quaternion x, y, z, w from scipy)."""
    return fields.fill_pose(Pose(), T)


def msg_to_pose(pose: Any) -> Mat:
    """geometry_msgs/Pose -> 4x4 transform (the quaternion is normalised; zero is an error)."""
    return fields.pose_of(pose)


def pose_stamped(T: NDArray[Any], header: Any) -> PoseStamped:
    msg = PoseStamped()
    msg.header = header
    msg.pose = pose_to_msg(T)
    return msg


def pose_array(transforms: Sequence[NDArray[Any]], header: Any) -> PoseArray:
    msg = PoseArray()
    msg.header = header
    msg.poses = [pose_to_msg(T) for T in transforms]
    return msg


def transform_stamped(T: NDArray[Any], header: Any, child_frame_id: str) -> TransformStamped:
    """4x4 T_parent_child -> geometry_msgs/TransformStamped (for a tf2 broadcaster)."""
    p = pose_to_msg(T)
    msg = TransformStamped()
    msg.header = header
    msg.child_frame_id = child_frame_id
    msg.transform.translation.x = p.position.x
    msg.transform.translation.y = p.position.y
    msg.transform.translation.z = p.position.z
    msg.transform.rotation = p.orientation
    return msg


# --- commands and odometry ---------------------------------------------------------------
def command_to_twist(cmd: Command) -> Twist:
    """Command (base_link, REP-103) -> geometry_msgs/Twist. A non-finite command is refused."""
    return fields.fill_twist(Twist(), cmd)


def twist_to_command(msg: Any) -> Command:
    """geometry_msgs/Twist -> Command (linear.x, linear.y, angular.z); NaN is an error."""
    return fields.command_of(msg)


def odometry_from_msg(msg: Any) -> Odometry:
    """nav_msgs/Odometry -> planar Odometry (yaw from the quaternion, body-frame twist);
    a non-finite pose or twist is an error."""
    return fields.odometry_of(msg, stamp_to_seconds(msg.header.stamp))


# --- visualisation ----------------------------------------------------------------------
@dataclass(frozen=True)
class MarkerVisual:
    """What RViz/Foxglove draws for one marker: its pose, edge length and label."""

    key: int  # unique per marker in the array (RViz ``id``)
    T_cam_marker: Mat
    size: float
    label: str


def marker_array(
    items: Sequence[MarkerVisual], header: Any, ns: str = "markerservo"
) -> MarkerArray:
    """A DELETEALL, then per marker a thin cube (2 % of the edge thick) and a text label."""
    out = MarkerArray()
    clear = Marker()
    clear.header = header
    clear.ns = ns
    clear.action = Marker.DELETEALL
    out.markers.append(clear)
    for it in items:
        cube = Marker()
        cube.header = header
        cube.ns = ns
        cube.id = 2 * it.key
        cube.type = Marker.CUBE
        cube.action = Marker.ADD
        cube.pose = pose_to_msg(it.T_cam_marker)
        cube.scale.x = cube.scale.y = float(it.size)
        cube.scale.z = max(1e-3, 0.02 * float(it.size))
        cube.color = ColorRGBA(r=0.1, g=0.8, b=0.1, a=0.8)
        text = Marker()
        text.header = header
        text.ns = ns + "_labels"
        text.id = 2 * it.key + 1
        text.type = Marker.TEXT_VIEW_FACING
        text.action = Marker.ADD
        # The label floats just above the top edge (marker y is up in its own frame).
        up = it.T_cam_marker[:3, :3] @ np.array([0.0, 0.75 * it.size, 0.0])
        T_text = it.T_cam_marker.copy()
        T_text[:3, 3] += up
        text.pose = pose_to_msg(T_text)
        text.scale.z = max(0.02, 0.4 * float(it.size))
        text.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
        text.text = it.label
        out.markers.append(cube)
        out.markers.append(text)
    return out
