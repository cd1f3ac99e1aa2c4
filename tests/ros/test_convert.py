"""Message conversions, tested on real ROS message classes without spinning a node."""

from __future__ import annotations

import array
import math
import sys

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="ROS 2 Python packages (the 'ros' extra) are not installed")

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry as OdometryMsg
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError
from markerservo.messages import Command
from markerservo.pose import rot_x, rot_y, rot_z, se3
from markerservo.ros import convert

pytestmark = pytest.mark.ros

RNG = np.random.default_rng(7)
H, W = 5, 7


def _random(shape: tuple[int, ...], dtype: type[np.generic]) -> np.ndarray:
    hi = 65535 if dtype is np.uint16 else 255
    return RNG.integers(0, hi + 1, size=shape).astype(dtype)


CASES = [
    ("rgb8", (H, W, 3), np.uint8, "rgb"),
    ("bgr8", (H, W, 3), np.uint8, "bgr"),
    ("mono8", (H, W), np.uint8, "gray"),
    ("bgra8", (H, W, 4), np.uint8, "bgra"),
    ("rgba8", (H, W, 4), np.uint8, "rgba"),
    ("mono16", (H, W), np.uint16, "gray"),
    ("16UC1", (H, W), np.uint16, "gray"),
]


@pytest.mark.parametrize(("encoding", "shape", "dtype", "color"), CASES)
def test_image_round_trip_each_encoding(
    encoding: str, shape: tuple[int, ...], dtype: type[np.generic], color: str
) -> None:
    img = _random(shape, dtype)
    msg = convert.numpy_to_image(img, encoding)
    assert (msg.height, msg.width, msg.encoding) == (H, W, encoding)
    assert msg.step == W * (shape[2] if len(shape) == 3 else 1) * np.dtype(dtype).itemsize
    back, order = convert.image_to_numpy(msg)
    assert order == color
    assert back.dtype == dtype and back.shape == shape
    np.testing.assert_array_equal(back, img)


@pytest.mark.parametrize(("encoding", "shape", "dtype", "color"), CASES)
def test_image_with_row_padding_is_read_by_step(
    encoding: str, shape: tuple[int, ...], dtype: type[np.generic], color: str
) -> None:
    img = _random(shape, dtype)
    row = img.reshape(H, -1).view(np.uint8).reshape(H, -1)
    padded = np.hstack([row, np.full((H, 6), 0xAB, np.uint8)])  # 6 junk bytes per row
    msg = Image(height=H, width=W, encoding=encoding, step=padded.shape[1])
    msg.is_bigendian = int(sys.byteorder == "big")
    msg.data = array.array("B", padded.tobytes())
    back, _ = convert.image_to_numpy(msg)
    np.testing.assert_array_equal(back, img)


def test_big_endian_mono16_is_swapped_to_native() -> None:
    img = np.array([[1, 256, 65535]], dtype=np.uint16)
    msg = Image(height=1, width=3, encoding="mono16", step=6, is_bigendian=1)
    msg.data = array.array("B", img.astype(">u2").tobytes())
    back, _ = convert.image_to_numpy(msg)
    assert back.dtype == np.uint16 and back.dtype.byteorder in ("=", "<", "|")
    np.testing.assert_array_equal(back, img)


def test_wrong_step_is_a_clear_error() -> None:
    msg = convert.numpy_to_image(_random((H, W, 3), np.uint8), "rgb8")
    msg.step = W * 3 - 1
    with pytest.raises(MarkerServoError, match="step"):
        convert.image_to_numpy(msg)


def test_step_too_large_for_data_is_a_clear_error() -> None:
    msg = convert.numpy_to_image(_random((H, W), np.uint8), "mono8")
    msg.step = W + 4  # claims padding the data does not have
    with pytest.raises(MarkerServoError, match="truncated"):
        convert.image_to_numpy(msg)


def test_truncated_data_is_a_clear_error() -> None:
    msg = convert.numpy_to_image(_random((H, W, 4), np.uint8), "bgra8")
    msg.data = msg.data[:-3]
    with pytest.raises(MarkerServoError, match="truncated"):
        convert.image_to_numpy(msg)


def test_unknown_encoding_and_wrong_array_are_errors() -> None:
    msg = convert.numpy_to_image(_random((H, W, 3), np.uint8), "rgb8")
    msg.encoding = "yuv422"
    with pytest.raises(MarkerServoError, match="unsupported image encoding 'yuv422'"):
        convert.image_to_numpy(msg)
    with pytest.raises(MarkerServoError, match="cannot be published as rgb8"):
        convert.numpy_to_image(_random((H, W), np.uint8), "rgb8")
    with pytest.raises(MarkerServoError, match="uint16"):
        convert.numpy_to_image(_random((H, W), np.uint8), "mono16")


@pytest.mark.parametrize(
    ("shape", "dtype", "color", "fmt"),
    [
        ((16, 24, 3), np.uint8, "bgr", "png"),
        ((16, 24, 3), np.uint8, "rgb", "png"),
        ((16, 24), np.uint8, "gray", "png"),
        ((16, 24, 4), np.uint8, "bgra", "png"),
        ((16, 24), np.uint16, "gray", "png"),
        ((16, 24, 3), np.uint8, "bgr", "jpeg"),
        ((16, 24), np.uint8, "gray", "jpeg"),
    ],
)
def test_compressed_round_trip(
    shape: tuple[int, ...], dtype: type[np.generic], color: str, fmt: str
) -> None:
    # Smooth content so that jpeg's loss stays small and measurable.
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]]
    base = (xx * 8 + yy * 4).astype(np.float64)
    if dtype is np.uint16:
        base *= 200
    img = base if len(shape) == 2 else np.dstack([base + 10 * k for k in range(shape[2])])
    img = img.astype(dtype)
    msg = convert.numpy_to_compressed(img, fmt, color=color)  # type: ignore[arg-type]
    assert fmt in msg.format
    back, order = convert.compressed_to_numpy(msg)
    expected = img
    if color == "rgb":
        expected = img[:, :, ::-1]
    assert order == {"gray": "gray", "bgra": "bgra"}.get(color, "bgr")
    assert back.shape == img.shape and back.dtype == dtype
    if fmt == "png":
        np.testing.assert_array_equal(back, expected)
    else:
        assert np.abs(back.astype(int) - expected.astype(int)).mean() < 3.0


def test_broken_compressed_image_is_an_error() -> None:
    msg = convert.numpy_to_compressed(np.zeros((8, 8, 3), np.uint8), "png")
    msg.data = msg.data[: len(msg.data) // 2]
    with pytest.raises(MarkerServoError, match="cannot decode"):
        convert.compressed_to_numpy(msg)
    with pytest.raises(MarkerServoError, match="no data"):
        convert.compressed_to_numpy(CompressedImage(format="jpeg"))
    with pytest.raises(MarkerServoError, match="depth"):
        convert.compressed_to_numpy(CompressedImage(format="16UC1; compressedDepth png"))


def _info(k: list[float], d: list[float], model: str = "plumb_bob") -> CameraInfo:
    msg = CameraInfo(width=640, height=480, distortion_model=model)
    msg.header.frame_id = "camera_optical_frame"
    msg.k = np.asarray(k, dtype=np.float64)
    msg.d = d
    msg.p = np.array([500.0, 0, 321, 0, 0, 505, 239, 0, 0, 0, 1, 0])
    return msg


K_LIST = [600.0, 0.0, 320.0, 0.0, 610.0, 240.0, 0.0, 0.0, 1.0]


def test_camera_info_raw_plumb_bob() -> None:
    cam = convert.camera_info_to_model(_info(K_LIST, [0.1, -0.05, 0.001, 0.002, 0.01]))
    assert cam.model == "plumb_bob" and cam.size == (640, 480)
    np.testing.assert_allclose(cam.K.ravel(), K_LIST)
    np.testing.assert_allclose(cam.dist, [0.1, -0.05, 0.001, 0.002, 0.01])
    assert cam.name == "camera_optical_frame"


def test_camera_info_rational_and_equidistant() -> None:
    d8 = [0.1, -0.05, 0.001, 0.002, 0.01, 0.2, 0.03, 0.004]
    cam = convert.camera_info_to_model(_info(K_LIST, d8, "rational_polynomial"))
    assert cam.model == "plumb_bob" and cam.dist.size == 8
    np.testing.assert_allclose(cam.dist, d8)
    fish = convert.camera_info_to_model(_info(K_LIST, [0.1, 0.01, -0.002, 0.0003], "equidistant"))
    assert fish.model == "fisheye"
    np.testing.assert_allclose(fish.dist, [0.1, 0.01, -0.002, 0.0003])
    empty = convert.camera_info_to_model(_info(K_LIST, [], ""))
    np.testing.assert_array_equal(empty.dist, np.zeros(5))


def test_camera_info_rectified_uses_p_without_distortion() -> None:
    cam = convert.camera_info_to_model(_info(K_LIST, [0.3, 0.1, 0, 0, 0]), use_rectified=True)
    np.testing.assert_allclose(cam.K, [[500, 0, 321], [0, 505, 239], [0, 0, 1]])
    np.testing.assert_array_equal(cam.dist, np.zeros(5))


@pytest.mark.parametrize("bad", [[0.0] * 9, [math.nan, 0, 320, 0, 600, 240, 0, 0, 1]])
def test_camera_info_rejects_zero_or_nan_k(bad: list[float]) -> None:
    with pytest.raises(MarkerServoError, match="K"):
        convert.camera_info_to_model(_info(bad, []))


def test_camera_info_rejects_zero_p_when_rectified_and_unknown_models() -> None:
    msg = _info(K_LIST, [])
    msg.p = np.zeros(12)
    with pytest.raises(MarkerServoError, match="P"):
        convert.camera_info_to_model(msg, use_rectified=True)
    with pytest.raises(MarkerServoError, match="distortion_model"):
        convert.camera_info_to_model(_info(K_LIST, [0.1], "kannala_brandt_9"))


def test_camera_info_binning_and_roi_follow_image_geometry() -> None:
    msg = _info(K_LIST, [])
    msg.binning_x = msg.binning_y = 2
    cam = convert.camera_info_to_model(msg)
    assert cam.size == (320, 240)
    np.testing.assert_allclose([cam.fx, cam.fy, cam.cx, cam.cy], [300, 305, 160, 120])
    msg = _info(K_LIST, [])
    msg.roi.x_offset, msg.roi.y_offset, msg.roi.width, msg.roi.height = 100, 50, 200, 100
    cam = convert.camera_info_to_model(msg)
    assert cam.size == (200, 100)
    np.testing.assert_allclose([cam.cx, cam.cy], [220, 190])


@pytest.mark.parametrize(
    "cam",
    [
        CameraModel(np.array(K_LIST).reshape(3, 3), [0.1, -0.05, 0.001, 0.002, 0.01], 640, 480),
        CameraModel(np.array(K_LIST).reshape(3, 3), [0.1, -0.05, 0, 0, 0.01, 0.2, 0, 0], 640, 480),
        CameraModel(np.array(K_LIST).reshape(3, 3), [0.1, 0.01, 0, 0], 640, 480, "fisheye"),
    ],
)
def test_camera_model_round_trip(cam: CameraModel) -> None:
    msg = convert.model_to_camera_info(cam, convert.make_header("cam", 1.5))
    assert msg.header.frame_id == "cam" and msg.header.stamp.sec == 1
    back = convert.camera_info_to_model(msg)
    assert back.model == cam.model and back.size == cam.size
    np.testing.assert_allclose(back.K, cam.K)
    np.testing.assert_allclose(back.dist, cam.dist)


def test_pose_round_trip_and_quaternion_convention() -> None:
    T = se3(rot_z(0.3) @ rot_y(-0.7) @ rot_x(2.9), [0.1, -0.2, 1.5])
    msg = convert.pose_to_msg(T)
    np.testing.assert_allclose(convert.msg_to_pose(msg), T, atol=1e-12)
    # 90 degrees about z: q = (0, 0, sin 45, cos 45) in ROS's x, y, z, w order.
    q = convert.pose_to_msg(se3(rot_z(math.pi / 2))).orientation
    np.testing.assert_allclose([q.x, q.y, q.z, q.w], [0, 0, math.sqrt(0.5), math.sqrt(0.5)])
    with pytest.raises(MarkerServoError, match="finite"):
        convert.pose_to_msg(np.full((4, 4), np.nan))
    bad = convert.pose_to_msg(T)
    bad.orientation.x = bad.orientation.y = bad.orientation.z = bad.orientation.w = 0.0
    with pytest.raises(MarkerServoError, match="quaternion"):
        convert.msg_to_pose(bad)


def test_pose_array_and_transform_keep_header() -> None:
    header = convert.make_header("cam_optical", 12.25)
    T = se3(rot_x(0.2), [0, 0, 1])
    arr = convert.pose_array([T, T], header)
    assert arr.header.frame_id == "cam_optical" and len(arr.poses) == 2
    tf = convert.transform_stamped(T, header, "marker_7")
    assert tf.child_frame_id == "marker_7" and tf.transform.translation.z == 1.0


def test_command_twist_round_trip_and_nan_refused() -> None:
    cmd = Command(0.2, -0.05, 1.3)
    tw = convert.command_to_twist(cmd)
    assert (tw.linear.x, tw.linear.y, tw.angular.z) == (0.2, -0.05, 1.3)
    assert convert.twist_to_command(tw) == cmd
    with pytest.raises(MarkerServoError, match="non-finite"):
        convert.command_to_twist(Command(math.nan, 0, 0))
    bad = Twist()
    bad.angular.z = math.inf
    with pytest.raises(MarkerServoError, match="non-finite"):
        convert.twist_to_command(bad)


def test_stamps_and_odometry() -> None:
    st = convert.seconds_to_stamp(3.000000001)
    assert (st.sec, st.nanosec) == (3, 1)
    assert convert.stamp_to_seconds(st) == pytest.approx(3.000000001, abs=1e-12)
    with pytest.raises(MarkerServoError):
        convert.seconds_to_stamp(-1.0)
    od = OdometryMsg()
    od.header.stamp = convert.seconds_to_stamp(2.5)
    od.pose.pose = convert.pose_to_msg(se3(rot_z(0.4), [1.0, 2.0, 0.0]))
    od.twist.twist.linear.x, od.twist.twist.angular.z = 0.1, -0.3
    o = convert.odometry_from_msg(od)
    assert (o.x, o.y, o.v, o.w, o.stamp) == (1.0, 2.0, 0.1, -0.3, 2.5)
    assert o.theta == pytest.approx(0.4)
    od.twist.twist.angular.z = math.nan  # a NaN twist never reaches the servo core
    with pytest.raises(MarkerServoError, match="odometry twist is not finite"):
        convert.odometry_from_msg(od)


def test_marker_array_has_deleteall_cube_and_label() -> None:
    from visualization_msgs.msg import Marker

    vis = convert.MarkerVisual(3, se3(None, [0, 0, 1]), 0.1, "id 3")
    arr = convert.marker_array([vis], convert.make_header("cam", 1.0))
    kinds = [m.type if m.action != Marker.DELETEALL else "clear" for m in arr.markers]
    assert kinds == ["clear", Marker.CUBE, Marker.TEXT_VIEW_FACING]
    cube, text = arr.markers[1], arr.markers[2]
    assert cube.scale.x == 0.1 and cube.scale.z < 0.01 and cube.header.frame_id == "cam"
    assert text.text == "id 3" and text.pose.position.y == pytest.approx(0.075)
