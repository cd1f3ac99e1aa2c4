"""Calibration file formats: ROS camera_info YAML, OpenCV FileStorage, MATLAB .mat, JSON."""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
import scipy.io

from markerservo.camera import CameraModel
from markerservo.camera_files import (
    FORMATS,
    detect_format,
    fov_deg,
    load_camera,
    read_camera,
    save_camera,
)
from markerservo.errors import MarkerServoError

SEED_002 = next(
    (Path(__file__).resolve().parents[1].parent / "shared" / "seeds").glob("002_*.txt"), None
)

K_TEST = np.array(
    [[612.3456789012345, 0.25, 321.123456789], [0.0, 610.9876543210987, 239.87654321], [0, 0, 1]]
)
DIST5 = np.array([0.1234567890123, -0.2345678901234, 1.5e-3, -2.5e-4, 3.1e-2])
DIST4_FISHEYE = np.array([0.0312, -0.0071, 1.25e-5, -3.0e-7])
DIST8 = np.array([0.1, -0.2, 1e-3, 2e-3, 0.03, 0.01, 0.02, 1e-20])

# The layout ROS camera_calibration writes to ost.yaml (ROS wiki MonocularCalibration).
OST_YAML = """\
image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [ 244.09275,    0.     ,  287.49266,
            0.     ,  243.87081,  212.51607,
            0.     ,    0.     ,    1.     ]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.010984, -0.005869, -0.000289, -0.000152, 0.000000]
rectification_matrix:
  rows: 3
  cols: 3
  data: [ 1.,  0.,  0.,
          0.,  1.,  0.,
          0.,  0.,  1.]
projection_matrix:
  rows: 3
  cols: 4
  data: [ 243.48383,    0.     ,  287.36791,    0.     ,
            0.     ,  243.34265,  212.06598,    0.     ,
            0.     ,    0.     ,    1.     ,    0.     ]
"""

OST_K = np.array([[244.09275, 0, 287.49266], [0, 243.87081, 212.51607], [0, 0, 1]])
OST_D = np.array([0.010984, -0.005869, -0.000289, -0.000152, 0.0])


def write(tmp_path: Path, name: str, text: str | bytes) -> Path:
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    return p


def assert_same(a: CameraModel, b: CameraModel) -> None:
    np.testing.assert_array_equal(a.K, b.K)
    np.testing.assert_array_equal(a.dist, b.dist)
    assert (a.width, a.height, a.model) == (b.width, b.height, b.model)


# --- round trips -----------------------------------------------------------------------

ROUND_TRIP_CASES = [
    pytest.param(ext, model, dist, id=f"{ext[1:]}-{label}")
    for ext in (".yaml", ".yml", ".xml", ".json", ".mat")
    for label, model, dist in (
        ("plumb_bob5", "plumb_bob", DIST5),
        ("fisheye", "fisheye", DIST4_FISHEYE),
        ("rational8", "plumb_bob", DIST8),
    )
    if not (ext == ".mat" and label != "plumb_bob5")
]


@pytest.mark.parametrize(("ext", "model", "dist"), ROUND_TRIP_CASES)
def test_round_trip_is_exact(tmp_path: Path, ext: str, model: str, dist: np.ndarray) -> None:
    cam = CameraModel(K_TEST, dist, 1280, 720, model)  # type: ignore[arg-type]
    path = tmp_path / f"cam{ext}"
    fmt = save_camera(cam, path)
    back, info = read_camera(path)
    assert info.format == fmt == detect_format(path)
    assert_same(back, cam)


@pytest.mark.parametrize("ext", [".yml", ".xml", ".json", ".mat"])
def test_round_trip_without_size(tmp_path: Path, ext: str) -> None:
    cam = CameraModel(K_TEST, DIST5)
    path = tmp_path / f"cam{ext}"
    cam.save(path)  # CameraModel.save delegates here
    back = CameraModel.load(path)
    assert back.width is None and back.height is None
    assert_same(back, cam)


def test_ros_refuses_a_model_without_size_instead_of_writing_zero(tmp_path: Path) -> None:
    with pytest.raises(MarkerServoError, match=r"cam\.yaml: ROS camera_info needs the image size"):
        save_camera(CameraModel(K_TEST, DIST5), tmp_path / "cam.yaml")
    assert not (tmp_path / "cam.yaml").exists()


def test_extension_picks_the_format(tmp_path: Path) -> None:
    cam = CameraModel(K_TEST, DIST5, 640, 480)
    expected = {
        ".yaml": "ros-yaml",
        ".yml": "opencv-yaml",
        ".xml": "opencv-xml",
        ".json": "json",
        ".mat": "matlab",
    }
    for ext, fmt in expected.items():
        assert save_camera(cam, tmp_path / f"c{ext}") == fmt
        assert detect_format(tmp_path / f"c{ext}") == fmt
    # content decides on reading, not the name
    (tmp_path / "c.yaml").rename(tmp_path / "really_ros.xml")
    assert detect_format(tmp_path / "really_ros.xml") == "ros-yaml"
    assert_same(load_camera(tmp_path / "really_ros.xml"), cam)
    # an explicit format overrides the extension
    save_camera(cam, tmp_path / "calib.txt", format="opencv-xml")
    assert detect_format(tmp_path / "calib.txt") == "opencv-xml"


def test_fisheye_survives_ros_as_equidistant(tmp_path: Path) -> None:
    cam = CameraModel(K_TEST, DIST4_FISHEYE, 800, 600, "fisheye", "overhead")
    save_camera(cam, tmp_path / "fish.yaml")
    text = (tmp_path / "fish.yaml").read_text()
    assert "distortion_model: equidistant" in text
    assert "cols: 4" in text
    # ... and through every other format and back to ROS
    path = tmp_path / "fish.yaml"
    for ext in (".yml", ".xml", ".json", ".yaml"):
        out = tmp_path / f"fish2{ext}"
        save_camera(load_camera(path), out)
        path = out
    back = load_camera(path)
    assert back.model == "fisheye"
    assert_same(back, cam)


def test_names_survive_ros_and_opencv(tmp_path: Path) -> None:
    cam = CameraModel(K_TEST, DIST5, 640, 480, name="front camera: left")
    for ext in (".yaml", ".yml", ".xml"):
        save_camera(cam, tmp_path / f"n{ext}")
        assert load_camera(tmp_path / f"n{ext}").name == "front camera: left"


def test_json_is_the_to_dict_form(tmp_path: Path) -> None:
    cam = CameraModel(K_TEST, DIST5, 640, 480)
    save_camera(cam, tmp_path / "c.json")
    assert json.loads((tmp_path / "c.json").read_text()) == cam.to_dict()


def test_matlab_save_refuses_what_matlab_cannot_hold(tmp_path: Path) -> None:
    with pytest.raises(MarkerServoError, match=r"fish\.mat.*equidistant"):
        save_camera(CameraModel(K_TEST, DIST4_FISHEYE, model="fisheye"), tmp_path / "fish.mat")
    with pytest.raises(MarkerServoError, match="rational"):
        save_camera(CameraModel(K_TEST, DIST8), tmp_path / "rat.mat")
    assert not (tmp_path / "fish.mat").exists()


def test_matlab_save_uses_matlab_conventions(tmp_path: Path) -> None:
    cam = CameraModel(K_TEST, DIST5, 1280, 720)
    save_camera(cam, tmp_path / "c.mat")
    s = scipy.io.loadmat(tmp_path / "c.mat")["cameraParams"][0, 0]
    assert s["K"][0, 2] == pytest.approx(cam.cx + 1) and s["K"][1, 2] == pytest.approx(cam.cy + 1)
    np.testing.assert_array_equal(s["ImageSize"].ravel(), [720, 1280])  # [height width]
    np.testing.assert_array_equal(s["RadialDistortion"].ravel(), DIST5[[0, 1, 4]])
    np.testing.assert_array_equal(s["TangentialDistortion"].ravel(), DIST5[[2, 3]])


def test_save_errors(tmp_path: Path) -> None:
    cam = CameraModel(K_TEST, DIST5, 640, 480)
    with pytest.raises(MarkerServoError, match=r"c\.txt.*extension"):
        save_camera(cam, tmp_path / "c.txt")
    with pytest.raises(MarkerServoError, match="does not exist"):
        save_camera(cam, tmp_path / "no" / "such" / "c.yaml")
    with pytest.raises(MarkerServoError, match="cannot save format"):
        save_camera(cam, tmp_path / "c.yaml", format="bogus")


# --- ROS -----------------------------------------------------------------------------


def test_ros_ost_yaml_by_hand(tmp_path: Path) -> None:
    path = write(tmp_path, "ost.yaml", OST_YAML)
    cam, info = read_camera(path)
    assert info.format == "ros-yaml" and info.description == FORMATS["ros-yaml"]
    np.testing.assert_array_equal(cam.K, OST_K)  # camera_matrix, not projection_matrix
    np.testing.assert_array_equal(cam.dist, OST_D)
    assert (cam.width, cam.height, cam.model, cam.name) == (640, 480, "plumb_bob", "narrow_stereo")


def test_ros_equidistant_and_rational(tmp_path: Path) -> None:
    fish = OST_YAML.replace("plumb_bob", "equidistant").replace(
        "cols: 5\n  data: [0.010984, -0.005869, -0.000289, -0.000152, 0.000000]",
        "cols: 4\n  data: [0.01, -0.002, 3e-4, -1e-05]",
    )
    cam = load_camera(write(tmp_path, "fish.yaml", fish))
    assert cam.model == "fisheye"
    # "1e-05" is a string to YAML 1.1; it must still be read as a number
    np.testing.assert_array_equal(cam.dist, [0.01, -0.002, 3e-4, -1e-5])
    rational = OST_YAML.replace("plumb_bob", "rational_polynomial").replace(
        "cols: 5\n  data: [0.010984, -0.005869, -0.000289, -0.000152, 0.000000]",
        "cols: 8\n  data: [1, 2, 3, 4, 5, 6, 7, 8]",
    )
    cam = load_camera(write(tmp_path, "rat.yaml", rational))
    assert cam.model == "plumb_bob" and cam.dist.tolist() == [1, 2, 3, 4, 5, 6, 7, 8]


def test_ros_lenient_ocr_spellings(tmp_path: Path) -> None:
    text = OST_YAML.replace("image_height", "image height").replace(
        "camera_matrix", "camera matrix"
    )
    cam = load_camera(write(tmp_path, "ocr.yaml", text))
    assert cam.height == 480
    np.testing.assert_array_equal(cam.K, OST_K)


def test_seed_002_garbled_text_is_a_clear_error(tmp_path: Path) -> None:
    if SEED_002 is None:
        pytest.skip("seed 002 not found beside the project")
    lines = SEED_002.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("image_width"))
    end = next(i for i in range(start, len(lines)) if lines[i].startswith("```"))
    path = write(tmp_path, "seed.yaml", "\n".join(lines[start:end]) + "\n")
    with pytest.raises(MarkerServoError, match=r"seed\.yaml: is not valid YAML"):
        load_camera(path)


def test_ros_camera_info_message_dump(tmp_path: Path) -> None:
    text = """\
header:
  stamp:
    sec: 0
    nanosec: 0
  frame_id: camera_optical
height: 480
width: 640
distortion_model: plumb_bob
d:
- 0.010984
- -0.005869
- -0.000289
- -0.000152
- 0.0
k:
- 244.09275
- 0.0
- 287.49266
- 0.0
- 243.87081
- 212.51607
- 0.0
- 0.0
- 1.0
r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
p: [243.48383, 0.0, 287.36791, 0.0, 0.0, 243.34265, 212.06598, 0.0, 0.0, 0.0, 1.0, 0.0]
binning_x: 0
binning_y: 0
---
"""
    cam, info = read_camera(write(tmp_path, "info.yaml", text))
    assert info.format == "ros-camera-info"
    np.testing.assert_array_equal(cam.K, OST_K)
    np.testing.assert_array_equal(cam.dist, OST_D)
    assert (cam.width, cam.height, cam.name) == (640, 480, "camera_optical")


# --- OpenCV FileStorage ----------------------------------------------------------------


@pytest.mark.parametrize("ext", [".yml", ".xml"])
@pytest.mark.parametrize(
    ("k_name", "d_name"),
    [("camera_matrix", "distortion_coefficients"), ("cameraMatrix", "dist_coeffs"), ("K", "D")],
)
def test_opencv_written_by_opencv(tmp_path: Path, ext: str, k_name: str, d_name: str) -> None:
    path = tmp_path / f"cv{ext}"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 1280)
    fs.write("image_height", 720)
    fs.write(k_name, K_TEST)
    fs.write(d_name, DIST5.reshape(-1, 1))  # OpenCV's calibration sample writes a column
    # what OpenCV's calibration sample writes besides the intrinsics
    fs.write("avg_reprojection_error", 0.21)
    fs.write("extrinsic_parameters", np.zeros((3, 6)))
    fs.write("image_points", np.zeros((3, 54, 2), np.float32).reshape(3, 54, 2))  # dt 2f
    fs.write("calibration_time", "Sun 13 Dec 2026 05:00:00 UTC")
    fs.release()
    cam, info = read_camera(path)
    assert info.format == ("opencv-xml" if ext == ".xml" else "opencv-yaml")
    assert k_name in info.detail
    np.testing.assert_array_equal(cam.K, K_TEST)
    np.testing.assert_array_equal(cam.dist, DIST5)
    assert (cam.width, cam.height, cam.model) == (1280, 720, "plumb_bob")


def test_opencv4_header_and_fisheye_flag(tmp_path: Path) -> None:
    # OpenCV 4.x writes "%YAML:1.0" (PyYAML cannot read it); the tutorial sets fisheye_model.
    text = """\
%YAML:1.0
---
calibration_time: "Tue 01 Dec 2026 10:00:00 UTC"
image_width: 800
image_height: 600
fisheye_model: 1
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 300., 0., 399.5, 0., 301., 299.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 4
   cols: 1
   dt: d
   data: [ 0.01, -0.002, 3.0e-04, -1.0e-05 ]
"""
    cam, info = read_camera(write(tmp_path, "out_camera_data.yml", text))
    assert info.format == "opencv-yaml"
    assert cam.model == "fisheye"
    np.testing.assert_array_equal(cam.dist, [0.01, -0.002, 3e-4, -1e-5])
    assert (cam.width, cam.height, cam.cx) == (800, 600, 399.5)


def test_yaml_with_other_distortion_names_is_not_silently_undistorted(tmp_path: Path) -> None:
    # a hand-written ROS-style file whose coefficients use OpenCV's name
    text = OST_YAML.replace("distortion_coefficients", "dist_coeffs")
    np.testing.assert_array_equal(load_camera(write(tmp_path, "a.yaml", text)).dist, OST_D)
    # OpenCV names without the %YAML header go to FileStorage
    plain = "cameraMatrix: [300, 0, 320, 0, 300, 240, 0, 0, 1]\ndistCoeffs: [0.1, 0.2, 0, 0, 0]\n"
    cam, info = read_camera(write(tmp_path, "b.yaml", plain))
    assert info.format == "opencv-yaml" and cam.dist.tolist() == [0.1, 0.2, 0, 0, 0]
    # an ost.yaml without coefficients was cut short (ROS writes zeros for none): refused,
    # not read as a lens without distortion
    text = OST_YAML[: OST_YAML.index("distortion_coefficients")]
    with pytest.raises(MarkerServoError, match=r"c\.yaml: has no distortion_coefficients .*cut"):
        read_camera(write(tmp_path, "c.yaml", text))


def test_opencv_resolution_written_as_size(tmp_path: Path) -> None:
    # OpenCV's interactive calibration app writes cameraResolution as a cv::Size
    for ext in (".yml", ".xml"):
        fs = cv2.FileStorage(str(tmp_path / f"r{ext}"), cv2.FILE_STORAGE_WRITE)
        fs.write("cameraMatrix", K_TEST)
        fs.write("dist_coeffs", DIST5)
        fs.write("cameraResolution", (1280, 720))
        fs.release()
        assert load_camera(tmp_path / f"r{ext}").size == (1280, 720)


def test_opencv_no_distortion_and_resolution_seq(tmp_path: Path) -> None:
    text = """\
%YAML:1.0
cameraMatrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 300., 0., 319.5, 0., 300., 239.5, 0., 0., 1. ]
cameraResolution: [ 640, 480 ]
"""
    cam = load_camera(write(tmp_path, "a.yml", text))
    assert cam.size == (640, 480)
    np.testing.assert_array_equal(cam.dist, np.zeros(5))


# --- MATLAB --------------------------------------------------------------------------

MATLAB_EXPECTED = {
    # file: (variable, K (OpenCV), dist (k1 k2 p1 p2 k3), (width, height) or None)
    "cameraParams_K_style.mat": (
        "params",
        [[597.79454081, 0, 326.27888401], [0, 596.16944625, 237.60534987], [0, 0, 1]],
        [0.060244520905, -0.129692848679, 0, 0, 0],
        (640, 480),
    ),
    "cameraParams_IntrinsicMatrix_style.mat": (
        "cameraParams",
        [[1074.8654, -1.6248, 658.6976], [0, 1069.0786, 499.5525], [0, 0, 1]],
        [0.50675339, -3.08978925, -0.00826079, 0.01933586, -4.26526635],
        None,
    ),
}


@pytest.mark.parametrize("name", sorted(MATLAB_EXPECTED))
def test_real_matlab_files(real_data: Path, name: str) -> None:
    variable, K, dist, size = MATLAB_EXPECTED[name]
    cam, info = read_camera(real_data / "matlab" / name)
    assert info.format == "matlab" and f"'{variable}'" in info.detail
    K_exp, d_exp = np.array(K), np.array(dist)
    got = [cam.fx, cam.fy, cam.cx, cam.cy]
    np.testing.assert_allclose(got, [K_exp[0, 0], K_exp[1, 1], K_exp[0, 2], K_exp[1, 2]], rtol=1e-6)
    np.testing.assert_allclose(cam.dist, d_exp, rtol=1e-6, atol=1e-12)
    # the README rounds the skew to 4 decimals (-1.6248), so compare it at that precision
    assert cam.K[0, 1] == pytest.approx(K_exp[0, 1], abs=5e-5)
    if size is None:
        assert cam.width is None and cam.height is None
    else:
        assert cam.size == size


def test_real_matlab_principal_point_and_transpose(real_data: Path) -> None:
    """The conventions themselves: cx = MATLAB cx − 1, K = IntrinsicMatrix', skew in K[0,1]."""
    from matio import load_from_mat

    raw = load_from_mat(str(real_data / "matlab" / "cameraParams_IntrinsicMatrix_style.mat"))
    saved = raw["cameraParams"].properties["any"]
    intrinsic = np.asarray(saved["IntrinsicMatrix"][0, 0], dtype=float)
    cam = load_camera(real_data / "matlab" / "cameraParams_IntrinsicMatrix_style.mat")
    expected = intrinsic.T.copy()
    expected[:2, 2] -= 1.0
    np.testing.assert_allclose(cam.K, expected, rtol=1e-12)
    assert cam.K[0, 1] == pytest.approx(intrinsic[1, 0]) and cam.K[0, 1] < 0


def test_real_matlab_converts_to_every_format(real_data: Path, tmp_path: Path) -> None:
    cam = load_camera(real_data / "matlab" / "cameraParams_K_style.mat")
    for ext in (".yaml", ".yml", ".xml", ".json", ".mat"):
        save_camera(cam, tmp_path / f"m{ext}")
        assert_same(load_camera(tmp_path / f"m{ext}"), cam)


def _patch_mat_class(src: Path, old: bytes, new: bytes) -> bytes:
    """Rename a class inside a MAT v5 file (same length): decompress each element, replace,
    recompress, and move the header's subsystem offset along with its element."""
    data = src.read_bytes()
    endian = "<" if data[126:128] == b"IM" else ">"
    (subsys,) = struct.unpack(endian + "q", data[116:124])
    out = bytearray(data[:128])
    pos = 128
    while pos + 8 <= len(data):
        typ, nbytes = struct.unpack(endian + "II", data[pos : pos + 8])
        body = data[pos + 8 : pos + 8 + nbytes]
        if pos == subsys:
            out[116:124] = struct.pack(endian + "q", len(out))
        if typ == 15:  # miCOMPRESSED
            body = zlib.compress(zlib.decompress(body).replace(old, new))
        out += struct.pack(endian + "II", typ, len(body)) + body
        pos += 8 + nbytes
    return bytes(out)


def test_matlab_object_of_unknown_class(real_data: Path, tmp_path: Path) -> None:
    data = _patch_mat_class(
        real_data / "matlab" / "cameraParams_K_style.mat", b"cameraParameters", b"stereoParameters"
    )
    path = write(tmp_path, "stereo.mat", data)
    with pytest.raises(
        MarkerServoError,
        match=r"stereo\.mat: MATLAB object of unsupported class: params \(stereoParameters\)",
    ):
        load_camera(path)


def _matlab_K(fx: float, fy: float, cx1: float, cy1: float, skew: float = 0.0) -> np.ndarray:
    return np.array([[fx, skew, cx1], [0, fy, cy1], [0, 0, 1]])


def test_matlab_struct_from_toStruct(tmp_path: Path) -> None:
    s = {
        "K": _matlab_K(500, 501, 321, 241, skew=0.5),
        "RadialDistortion": np.array([[0.1, -0.2, 0.03]]),
        "TangentialDistortion": np.array([[0.001, -0.002]]),
        "ImageSize": np.array([[480, 640]]),  # [height width]
    }
    scipy.io.savemat(tmp_path / "s.mat", {"calib": s})
    cam, info = read_camera(tmp_path / "s.mat")
    assert "'calib' (struct)" in info.detail
    np.testing.assert_array_equal(cam.K, [[500, 0.5, 320], [0, 501, 240], [0, 0, 1]])
    np.testing.assert_array_equal(cam.dist, [0.1, -0.2, 0.001, -0.002, 0.03])
    assert cam.size == (640, 480)


def test_matlab_old_intrinsic_matrix_is_transposed(tmp_path: Path) -> None:
    K_matlab = _matlab_K(500, 501, 321, 241, skew=0.5)
    scipy.io.savemat(
        tmp_path / "old.mat",
        {"IntrinsicMatrix": K_matlab.T, "RadialDistortion": np.array([[0.1, -0.2]])},
    )
    cam, info = read_camera(tmp_path / "old.mat")
    assert info.detail.startswith("plain variables, IntrinsicMatrix'")
    np.testing.assert_array_equal(cam.K, [[500, 0.5, 320], [0, 501, 240], [0, 0, 1]])
    np.testing.assert_array_equal(cam.dist, [0.1, -0.2, 0, 0, 0])
    assert cam.width is None


def test_matlab_cameraIntrinsics_fields(tmp_path: Path) -> None:
    s = {
        "FocalLength": np.array([[500.0, 501.0]]),
        "PrincipalPoint": np.array([[321.0, 241.0]]),
        "Skew": 0.0,
        "ImageSize": np.array([[480, 640]]),
        "RadialDistortion": np.array([[0.1, -0.2]]),
        "TangentialDistortion": np.array([[0.0, 0.0]]),
    }
    scipy.io.savemat(tmp_path / "i.mat", {"intrinsics": s})
    cam = load_camera(tmp_path / "i.mat")
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (500, 501, 320, 240)


def test_matlab_errors(tmp_path: Path) -> None:
    K_matlab = _matlab_K(500, 501, 321, 241)
    scipy.io.savemat(tmp_path / "t.mat", {"K": K_matlab.T})
    with pytest.raises(MarkerServoError, match="transposed"):
        load_camera(tmp_path / "t.mat")
    scipy.io.savemat(tmp_path / "two.mat", {"a": {"K": K_matlab}, "b": {"K": K_matlab}})
    with pytest.raises(MarkerServoError, match=r"two\.mat: holds 2 cameras \(a, b\)"):
        load_camera(tmp_path / "two.mat")
    scipy.io.savemat(tmp_path / "none.mat", {"x": np.eye(2)})
    with pytest.raises(MarkerServoError, match=r"none\.mat: no camera.*'x'"):
        load_camera(tmp_path / "none.mat")
    scipy.io.savemat(
        tmp_path / "r.mat", {"K": K_matlab, "RadialDistortion": np.array([[1.0, 2, 3, 4]])}
    )
    with pytest.raises(MarkerServoError, match="RadialDistortion must have 2 or 3 values"):
        load_camera(tmp_path / "r.mat")
    write(tmp_path, "bad.mat", b"MATLAB 5.0 MAT-file, truncated" + b"\0" * 40)
    with pytest.raises(MarkerServoError, match=r"bad\.mat: is not a readable MAT-file"):
        load_camera(tmp_path / "bad.mat")


# --- malformed files -----------------------------------------------------------------

BAD_ROS = [
    (
        "1x4 camera_matrix",
        OST_YAML.replace(
            "rows: 3\n  cols: 3\n  data: [ 244.09275,    0.     ,  287.49266,\n            0.     ,  243.87081,  212.51607,\n            0.     ,    0.     ,    1.     ]",
            "rows: 1\n  cols: 4\n  data: [1, 2, 3, 4]",
        ),
        "camera_matrix must be a 3x3 matrix, got 1x4",
    ),
    ("nan", OST_YAML.replace("244.09275", ".nan", 1), "NaN"),
    ("fx<=0", OST_YAML.replace("244.09275", "-244.09275", 1), "focal lengths must be positive"),
    ("length", OST_YAML.replace("cols: 5", "cols: 6"), "says 1x6 = 6 values but data has 5"),
    (
        "model",
        OST_YAML.replace("plumb_bob", "kannala_brandt"),
        "unknown distortion_model 'kannala_brandt'",
    ),
    (
        "text",
        OST_YAML.replace("0.010984", "abc"),
        r"distortion_coefficients.data\[0\] is 'abc', not a number",
    ),
    (
        "no cols",
        OST_YAML.replace("  cols: 3\n", "", 1),
        "camera_matrix needs rows, cols and data; missing cols",
    ),
    (
        "2-D dist",
        OST_YAML.replace(
            "rows: 1\n  cols: 5\n  data: [0.010984, -0.005869, -0.000289, -0.000152, 0.000000]",
            "rows: 2\n  cols: 2\n  data: [1, 2, 3, 4]",
        ),
        "single row or column",
    ),
    (
        "width",
        OST_YAML.replace("image_width: 640", "image_width: 640.5"),
        "image_width must be a positive integer",
    ),
    (
        "fisheye 5",
        OST_YAML.replace("plumb_bob", "equidistant"),
        "fisheye distortion needs 4 coefficients",
    ),
    (
        "inf width",
        OST_YAML.replace("image_width: 640", "image_width: .inf"),
        "image_width must be a positive integer",
    ),
    (
        "huge int",
        OST_YAML.replace("244.09275", "1" + "0" * 400, 1),
        r"camera_matrix.data\[0\] is 1000.*out of range",
    ),
    ("5000 digits", OST_YAML.replace("244.09275", "1" * 5000, 1), "is not valid YAML"),
]


@pytest.mark.parametrize(("label", "text", "message"), BAD_ROS, ids=[b[0] for b in BAD_ROS])
def test_malformed_ros(tmp_path: Path, label: str, text: str, message: str) -> None:
    path = write(tmp_path, "bad.yaml", text)
    with pytest.raises(MarkerServoError, match=rf"^{path}: .*{message}"):
        load_camera(path)


def test_malformed_opencv(tmp_path: Path) -> None:
    fs = cv2.FileStorage(str(tmp_path / "m.yml"), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.array([[1.0, 2.0, 3.0, 4.0]]))
    fs.release()
    with pytest.raises(
        MarkerServoError, match=r"m\.yml: camera_matrix must be a 3x3 matrix, got 1x4"
    ):
        load_camera(tmp_path / "m.yml")
    fs = cv2.FileStorage(str(tmp_path / "ch.yml"), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.zeros((3, 3, 2), np.float32))
    fs.release()
    with pytest.raises(MarkerServoError, match="camera_matrix has 2 channels"):
        load_camera(tmp_path / "ch.yml")
    nd = "%YAML:1.0\nK: [1, 0, 1, 0, 1, 1, 0, 0, 1]\nD: !!opencv-nd-matrix\n  sizes: [ 5 ]\n  dt: d\n  data: [ 0.1, 0.2 ]\n"
    with pytest.raises(MarkerServoError, match=r"D has sizes \[5\] but 2 data values"):
        load_camera(write(tmp_path, "nd.yml", nd))
    write(tmp_path, "broken.yml", "%YAML:1.0\ncamera_matrix: [1, 2\n")
    with pytest.raises(MarkerServoError, match=r"broken\.yml: is not valid OpenCV FileStorage"):
        load_camera(tmp_path / "broken.yml")
    write(tmp_path, "nok.xml", '<?xml version="1.0"?>\n<opencv_storage><x>1</x></opencv_storage>\n')
    with pytest.raises(MarkerServoError, match=r"nok\.xml: no camera matrix"):
        load_camera(tmp_path / "nok.xml")
    write(tmp_path, "other.xml", '<?xml version="1.0"?>\n<svg></svg>\n')
    with pytest.raises(MarkerServoError, match="not OpenCV FileStorage"):
        load_camera(tmp_path / "other.xml")
    entity = '<?xml version="1.0"?>\n<!DOCTYPE l [<!ENTITY a "aaaa">]>\n<opencv_storage/>\n'
    with pytest.raises(MarkerServoError, match="DOCTYPE"):
        load_camera(write(tmp_path, "ent.xml", entity))


def test_malformed_json(tmp_path: Path) -> None:
    good = CameraModel(K_TEST, DIST5).to_dict()
    cases = {
        "nan.json": (json.dumps({**good, "dist": [float("nan"), 0, 0, 0, 0]}), "NaN"),
        "k.json": (json.dumps({**good, "K": [[1, 2, 3, 4]]}), "K must be a 3x3 matrix, got 1x4"),
        "fx.json": (
            json.dumps({**good, "K": [[0, 0, 1], [0, 1, 1], [0, 0, 1]]}),
            "focal lengths must be positive",
        ),
        "trunc.json": (json.dumps(good)[:40], "is not valid JSON"),
        "list.json": ("[1, 2, 3]", "JSON must be an object"),
        "model.json": (json.dumps({**good, "model": "omni"}), "unknown distortion_model 'omni'"),
        "digits.json": ('{"K": ' + "9" * 5000 + "}", "is not valid JSON"),
    }
    for name, (text, message) in cases.items():
        with pytest.raises(MarkerServoError, match=rf"{name}: .*{message}"):
            load_camera(write(tmp_path, name, text))


def test_yaml_bomb_is_rejected(tmp_path: Path) -> None:
    # "billion laughs": 9 levels of 9 aliases = 9^9 strings if expanded
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for i in range(1, 10):
        refs = ",".join([f"*a{i - 1}"] * 9)
        lines.append(f"a{i}: &a{i} [{refs}]")
    lines.append("camera_matrix: *a9")
    path = write(tmp_path, "bomb.yaml", "\n".join(lines) + "\n")
    with pytest.raises(MarkerServoError, match=r"bomb\.yaml: .*aliases .* not allowed"):
        load_camera(path)


def test_deep_nesting_and_huge_files_are_rejected(tmp_path: Path) -> None:
    with pytest.raises(MarkerServoError, match=r"deep\.yaml: "):
        load_camera(
            write(tmp_path, "deep.yaml", "camera_matrix: " + "[" * 50_000 + "]" * 50_000 + "\n")
        )
    big = tmp_path / "big.yaml"
    with big.open("w") as f:
        f.write("camera_matrix: [" + "0," * 2_500_000 + "0]\n")
    with pytest.raises(MarkerServoError, match=r"big\.yaml: is \d+ bytes, too large"):
        load_camera(big)


def test_missing_empty_binary_directory(tmp_path: Path) -> None:
    with pytest.raises(MarkerServoError, match=r"nope\.yaml: no such file"):
        load_camera(tmp_path / "nope.yaml")
    with pytest.raises(MarkerServoError, match=r"empty\.yaml: is empty"):
        load_camera(write(tmp_path, "empty.yaml", "  \n\n"))
    png = cv2.imencode(".png", np.zeros((4, 4), np.uint8))[1].tobytes()
    with pytest.raises(MarkerServoError, match=r"img\.yaml: is a binary file"):
        load_camera(write(tmp_path, "img.yaml", png))
    with pytest.raises(MarkerServoError, match="is not a file"):
        load_camera(tmp_path)
    with pytest.raises(
        MarkerServoError, match=r"other\.yaml: YAML does not look like a camera calibration"
    ):
        load_camera(write(tmp_path, "other.yaml", "name: robot\nspeed: 3\n"))
    with pytest.raises(MarkerServoError, match="is not a mapping"):
        load_camera(write(tmp_path, "scalar.yaml", "hello\n"))


def test_fov_matches_from_fov() -> None:
    cam = CameraModel.from_fov(640, 480, 60.0, 45.0)
    hfov, vfov = fov_deg(cam) or (0.0, 0.0)
    assert hfov == pytest.approx(60.0) and vfov == pytest.approx(45.0)
    assert fov_deg(CameraModel(cam.K)) is None


def test_mutated_files_never_escape_as_tracebacks(tmp_path: Path) -> None:
    """Truncated, bit-flipped and junk-spliced copies of every format either load or raise
    one single-line MarkerServoError naming the file (deterministic seed)."""
    import random

    rng = random.Random(1234)
    cam = CameraModel(K_TEST, DIST5, 640, 480, name="cam")
    seeds: dict[str, bytes] = {".ost.yaml": OST_YAML.encode()}
    for ext in (".yaml", ".yml", ".xml", ".json", ".mat"):
        save_camera(cam, tmp_path / f"seed{ext}")
        seeds[ext] = (tmp_path / f"seed{ext}").read_bytes()
    errors = 0
    for ext, data in seeds.items():
        for _ in range(60):
            b = bytearray(data)
            op = rng.randrange(3)
            if op == 0:
                b = b[: rng.randrange(len(b))]
            elif op == 1:
                for _ in range(rng.randrange(1, 4)):
                    b[rng.randrange(len(b))] = (
                        ord(rng.choice("09-.e,:[]{} \n&*!a"))
                        if ext != ".mat"
                        else rng.randrange(256)
                    )
            else:
                j = rng.randrange(len(b))
                del b[j : j + rng.randrange(1, 20)]
            path = write(tmp_path, f"mutant{ext}", bytes(b))
            try:
                load_camera(path)
            except MarkerServoError as exc:
                errors += 1
                assert str(exc).startswith(f"{path}: ") and "\n" not in str(exc)
    assert errors > 100  # most mutants are broken; the test must have exercised the errors


# --- MATLAB: nothing read from other files, nothing expanded beyond a calibration --------


def _v73_camera(path: Path, **extra: np.ndarray) -> None:
    """A MATLAB v7.3 (HDF5) MAT-file with K, RadialDistortion and ImageSize variables."""
    from matio import save_to_mat

    variables = {
        "K": np.array([[600.0, 0, 320], [0, 600, 240], [0, 0, 1]]),
        "RadialDistortion": np.array([[0.1, 0.2]]),
        "ImageSize": np.array([[480.0, 640.0]]),
        **extra,
    }
    save_to_mat(str(path), variables, version="v7.3")


def _matlab_double(ds: object) -> None:
    ds.attrs["MATLAB_class"] = np.bytes_("double")  # type: ignore[attr-defined]


@pytest.mark.parametrize("how", ["external_storage", "external_link", "virtual_dataset"])
def test_matlab_v73_never_reads_other_files(tmp_path: Path, how: str) -> None:
    """A crafted v7.3 file pointing RadialDistortion at another file's bytes (here 16 bytes
    of a "secret" that decode as 1234.5, 6789.25) is refused, naming file and what."""
    import h5py

    secret = tmp_path / "secret.bin"
    secret.write_bytes(struct.pack("<2d", 1234.5, 6789.25))
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as g:
        _matlab_double(g.create_dataset("x", data=np.array([[1234.5], [6789.25]])))
    path = tmp_path / f"{how}.mat"
    _v73_camera(path)
    with h5py.File(path, "r+") as f:
        del f["RadialDistortion"]
        if how == "external_storage":
            ds = f.create_dataset(
                "RadialDistortion", shape=(2, 1), dtype="<f8", external=[(str(secret), 0, 16)]
            )
            _matlab_double(ds)
        elif how == "external_link":
            f["RadialDistortion"] = h5py.ExternalLink(str(other), "/x")
        else:
            layout = h5py.VirtualLayout(shape=(2, 1), dtype="<f8")
            layout[:] = h5py.VirtualSource(str(other), "x", shape=(2, 1))
            _matlab_double(f.create_virtual_dataset("RadialDistortion", layout))
    words = {
        "external_storage": "external file",
        "external_link": "external link",
        "virtual_dataset": "virtual dataset",
    }[how]
    with pytest.raises(MarkerServoError, match=rf"{how}\.mat: MAT-file \(HDF5\) .*{words}") as exc:
        read_camera(path)
    assert "\n" not in str(exc.value) and "refused" in str(exc.value)
    # the same file without the crafted part reads
    _v73_camera(path)
    assert read_camera(path)[0].dist[:2].tolist() == [0.1, 0.2]


def test_matlab_v73_huge_dataset_is_refused(tmp_path: Path) -> None:
    """A gzip-compressed dataset of 2e6 zeros is a few kB on disk; it is refused unread."""
    import h5py

    path = tmp_path / "bomb73.mat"
    _v73_camera(path)
    with h5py.File(path, "r+") as f:
        ds = f.create_dataset("Extra", data=np.zeros((2000, 1000)), compression="gzip")
        _matlab_double(ds)
    assert path.stat().st_size < 200_000
    with pytest.raises(MarkerServoError, match=r"bomb73\.mat: .*2000000 elements.*refused"):
        read_camera(path)


def _v5_bomb(path: Path, arrays: int, shape: tuple[int, int]) -> None:
    K = np.array([[600.0, 0, 320], [0, 600, 240], [0, 0, 1]])
    variables = {"K": K, **{f"pad{i}": np.zeros(shape) for i in range(arrays)}}
    scipy.io.savemat(path, variables, do_compression=True)


def test_matlab_v5_compression_bombs_are_refused(tmp_path: Path) -> None:
    # one array far larger than any calibration
    _v5_bomb(tmp_path / "big.mat", 1, (2000, 1000))
    with pytest.raises(MarkerServoError, match=r"big\.mat: .*2000000 elements .*refused"):
        read_camera(tmp_path / "big.mat")
    # many arrays within the element limit that inflate beyond the decompressed limit
    _v5_bomb(tmp_path / "many.mat", 9, (1000, 1000))
    assert (tmp_path / "many.mat").stat().st_size < 1_000_000
    with pytest.raises(MarkerServoError, match=r"many\.mat: MAT-file data expands beyond"):
        read_camera(tmp_path / "many.mat")


def test_matlab_v5_declared_dimensions_are_bounded(tmp_path: Path) -> None:
    """A cell array whose header claims 1 x 2e7 cells (the reader would allocate them all
    before noticing the file holds none): 60 bytes on disk, refused before reading."""

    def element(mdtype: int, body: bytes) -> bytes:
        return struct.pack("<II", mdtype, len(body)) + body + b"\0" * (-len(body) % 8)

    cell = element(
        14,
        element(6, struct.pack("<II", 1, 0))  # array flags: mxCELL_CLASS
        + element(5, struct.pack("<ii", 1, 20_000_000))  # dimensions
        + element(1, b"c"),  # name
    )
    header = b"MATLAB 5.0 MAT-file".ljust(116, b" ") + b"\0" * 8 + struct.pack("<H", 0x0100)
    path = write(tmp_path, "cells.mat", header + b"IM" + cell)
    with pytest.raises(MarkerServoError, match=r"cells\.mat: .*20000000 elements"):
        read_camera(path)


# --- issue 13: lossless round trips, truncated files, sizes, hostile paths ---------------

NAMES = [
    "", "front", "front camera: left", "123", "1.50", "0x1F", "010", "yes", "null", "~", "on",
    ".inf", "NaN", "1e-05", 'a"b', "a'b", "back\\slash", "new\nline", "tab\tx", "  spaced  ",
    "#hash", "ünï", "😀", "[x], {y}", "&anchor *alias !tag", "<xml> & more", "\x1b[2J\x07",
    "\x9b\u2028\ufeff", '"quoted"', "x" * 300,
]  # fmt: skip
MODELS = {
    "plumb_bob4": ("plumb_bob", DIST5[:4]),
    "plumb_bob5": ("plumb_bob", DIST5),
    "rational8": ("plumb_bob", DIST8),
    "rational8-zero-k4k6": ("plumb_bob", np.array([*DIST5, 0.0, 0.0, 0.0])),
    "fisheye": ("fisheye", DIST4_FISHEYE),
}


def _writable(ext: str, model: str, dist: np.ndarray) -> bool:
    # MATLAB has no fisheye and no k4..k6 (saving those is refused, tested above)
    return ext != ".mat" or (model == "plumb_bob" and not np.any(dist[5:]))


@pytest.mark.parametrize("ext", [".yaml", ".yml", ".xml", ".json", ".mat"])
def test_every_writable_format_round_trips_everything(tmp_path: Path, ext: str) -> None:
    """Model, K, the distortion vector as it was (4, 5 or 8 values), size and name, for
    names YAML would retype (yes, 010, 1.50), quote, escape or fold, through each writer."""
    checked = 0
    for label, (model, dist) in MODELS.items():
        for size in ((1280, 720), (None, None)):
            for name in NAMES:
                if not _writable(ext, model, dist) or (ext == ".yaml" and size[0] is None):
                    continue
                cam = CameraModel(K_TEST, dist, *size, model, name)  # type: ignore[arg-type]
                path = tmp_path / f"c{ext}"
                save_camera(cam, path)
                back = load_camera(path)
                what = f"{label} {size} {name!r}"
                assert back.model == cam.model and back.name == cam.name, what
                assert (back.width, back.height) == size, what
                np.testing.assert_array_equal(back.K, cam.K, err_msg=what)
                assert back.dist.shape == cam.dist.shape, what
                np.testing.assert_array_equal(back.dist, cam.dist, err_msg=what)
                checked += 1
    assert checked >= 2 * len(NAMES) * (3 if ext == ".mat" else 5) // (2 if ext == ".yaml" else 1)


def test_matlab_keeps_the_opencv_vector_only_when_it_is_matlabs_lens(tmp_path: Path) -> None:
    s = {
        "K": _matlab_K(500, 501, 321, 241),
        "RadialDistortion": np.array([[0.1, -0.2]]),
        "TangentialDistortion": np.array([[0.0, 0.0]]),
        "OpenCVDistortion": np.array([[0.3, -0.2, 0.0, 0.0]]),  # edited: not the same lens
    }
    scipy.io.savemat(tmp_path / "s.mat", {"calib": s})
    np.testing.assert_array_equal(load_camera(tmp_path / "s.mat").dist, [0.1, -0.2, 0, 0, 0])


def _cuts(text: str) -> list[str]:
    """``text`` cut after each line, and in the middle of each line."""
    lines = text.splitlines(keepends=True)
    out = []
    for i in range(1, len(lines)):
        out.append("".join(lines[:i]))
        out.append("".join(lines[:i]) + lines[i][: len(lines[i]) // 2])
    return out


@pytest.mark.parametrize("ext", [".yaml", ".yml", ".xml", ".json"])
def test_a_file_cut_short_is_refused_never_read_as_another_camera(tmp_path: Path, ext: str) -> None:
    """Our own files cut anywhere: refused, or (cut in the trailing R/P blocks) the very
    same camera. Never zero distortion, a distortion list cut short, or a lost name."""
    cam = CameraModel(K_TEST, DIST5, 1280, 720, name="front")
    save_camera(cam, tmp_path / f"full{ext}")
    text = (tmp_path / f"full{ext}").read_text()
    refused = 0
    for i, cut in enumerate(_cuts(text)):
        path = write(tmp_path, f"cut{i}{ext}", cut)
        try:
            back = load_camera(path)
        except MarkerServoError as exc:
            assert str(exc).startswith(f"{path}: ") and "\n" not in str(exc)
            refused += 1
            continue
        assert_same(back, cam)
        assert back.name == cam.name, cut
    assert refused > 10


def test_a_camera_info_message_cut_short_is_refused(tmp_path: Path) -> None:
    msg = (
        "header:\n  frame_id: cam\nheight: 720\nwidth: 1280\ndistortion_model: plumb_bob\n"
        "d:\n- 0.1\n- -0.2\n- 0.001\n- 0.002\n- 0.03\n"
        "k:\n- 600.0\n- 0.0\n- 640.0\n- 0.0\n- 600.0\n- 360.0\n- 0.0\n- 0.0\n- 1.0\n"
    )
    full = load_camera(write(tmp_path, "msg.yaml", msg))
    for i, cut in enumerate(_cuts(msg)):
        path = write(tmp_path, f"cut{i}.yaml", cut)
        try:
            back = load_camera(path)
        except MarkerServoError:
            continue
        assert_same(back, full)  # only a cut inside the last "1.0" can still be the camera
    with pytest.raises(
        MarkerServoError, match=r"no\.yaml: .*CameraInfo has no d \(is the file cut short"
    ):
        load_camera(
            write(
                tmp_path,
                "no.yaml",
                msg.replace("d:\n- 0.1\n- -0.2\n- 0.001\n- 0.002\n- 0.03\n", ""),
            )
        )
    no_dist = msg.replace("d:\n- 0.1\n- -0.2\n- 0.001\n- 0.002\n- 0.03\n", "d: []\n")
    assert not load_camera(write(tmp_path, "none.yaml", no_dist)).distorted


def test_opencv_naming_a_model_without_coefficients_is_cut_short(tmp_path: Path) -> None:
    text = "%YAML:1.0\ndistortion_model: plumb_bob\ncameraMatrix: [300, 0, 320, 0, 300, 240, 0, 0, 1]\n"
    with pytest.raises(MarkerServoError, match=r"a\.yml: names a distortion model but has no"):
        load_camera(write(tmp_path, "a.yml", text))
    # a file with only K (no model named) is a lens without distortion, and says so
    cam, info = read_camera(
        write(tmp_path, "b.yml", "%YAML:1.0\nK: [300, 0, 320, 0, 300, 240, 0, 0, 1]\n")
    )
    assert not cam.distorted and "assumed none" in info.detail


def test_matlab_without_radial_distortion_is_refused(tmp_path: Path) -> None:
    scipy.io.savemat(tmp_path / "k.mat", {"K": _matlab_K(500, 501, 321, 241)})
    with pytest.raises(MarkerServoError, match=r"k\.mat: .*no RadialDistortion \(is the file cut"):
        load_camera(tmp_path / "k.mat")


def test_opencv_yaml_strings_are_opencvs_not_yaml_11s(tmp_path: Path) -> None:
    text = (
        "%YAML:1.0\ncamera_name: yes\nK: [300, 0, 320, 0, 300, 240, 0, 0, 1]\nD: [0, 0, 0, 0, 0]\n"
    )
    assert load_camera(write(tmp_path, "a.yml", text)).name == "yes"


def test_opencv_xml_control_characters_and_quotes_written_by_opencv(tmp_path: Path) -> None:
    fs = cv2.FileStorage(str(tmp_path / "n.xml"), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_name", 'a "b"\x1b\n')
    fs.write("cameraMatrix", K_TEST)
    fs.write("dist_coeffs", DIST5)
    fs.release()
    assert "&#x1b;" in (tmp_path / "n.xml").read_text()  # XML 1.0 forbids it; OpenCV writes it
    assert load_camera(tmp_path / "n.xml").name == 'a "b"\x1b\n'
    bad = (
        '<?xml version="1.0"?>\n<opencv_storage><camera_name>"open</camera_name></opencv_storage>\n'
    )
    with pytest.raises(MarkerServoError, match="unbalanced quote"):
        load_camera(write(tmp_path, "q.xml", bad))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("image_width: 640\nimage_height: 0\n", "stores the image width but not its height"),
        ("image_height: 480\n", "stores the image height but not its width"),
        (
            "image_width: 1000000000000\nimage_height: 480\n",
            "image_width is 1000000000000 pixels, not a plausible",
        ),
        (
            "image_width: 100\nimage_height: 80\n",
            r"principal point \(287\.493, 212\.516\) lies outside the 100x80",
        ),
    ],
)
def test_sizes_that_cannot_be_the_calibrations(tmp_path: Path, text: str, message: str) -> None:
    body = OST_YAML.replace("image_width: 640\nimage_height: 480\n", text)
    with pytest.raises(MarkerServoError, match=rf"c\.yaml: {message}"):
        load_camera(write(tmp_path, "c.yaml", body))


def test_paths_that_cannot_be_read_are_one_line_errors(tmp_path: Path) -> None:
    import os

    long_name = tmp_path / ("x" * 300 + ".yaml")
    long_path = Path("/".join(["d" * 200] * 25)) / "c.yaml"
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # opening it would wait for a writer for ever
    loop = tmp_path / "loop.yaml"
    os.symlink(loop.name, loop)
    for path, message in (
        (long_name, "path is too long"),
        (long_path, "path is too long"),
        (fifo, "not a regular file"),
        (loop, "cannot be opened"),
    ):
        with pytest.raises(MarkerServoError, match=message) as exc:
            load_camera(path)
        text = str(exc.value)
        assert "\n" not in text and len(text) < 400, text  # a 5,000-character path is cut
    with pytest.raises(MarkerServoError, match="path is too long"):
        save_camera(CameraModel(K_TEST, DIST5, 640, 480), tmp_path / ("y" * 300 + ".json"))


def test_deep_xml_is_one_line(tmp_path: Path) -> None:
    deep = "<opencv_storage>" + "<a>" * 5000 + "1" + "</a>" * 5000 + "</opencv_storage>"
    with pytest.raises(MarkerServoError, match=r"deep\.xml: XML is nested too deeply") as exc:
        load_camera(write(tmp_path, "deep.xml", deep))
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize(
    ("offset", "value", "message"),
    [
        # the type of K's data element: 9 (miDOUBLE) -> 0x7009, which no MAT type is
        (177, 0x70, "corrupt data element: type 28681, size 72"),
        # K's array flags say "complex", but the file holds no imaginary part
        (145, 0x08, "an array of class 6 with 4 parts, not the 5 its flags say"),
        (145, 0x40, "array flags 0x4006 name no MATLAB class"),
    ],
)
def test_matlab_v5_corruption_that_crashes_the_readers_is_refused(
    tmp_path: Path, offset: int, value: int, message: str
) -> None:
    """scipy's and mat-io's v5 reader (shared Cython) index tables with these unchecked:
    a segmentation fault, so the file is refused before they see it. In a child process,
    so a regression fails this test instead of killing the test run."""
    import subprocess
    import sys

    scipy.io.savemat(tmp_path / "k.mat", {"K": _matlab_K(500, 501, 321, 241)})
    data = bytearray((tmp_path / "k.mat").read_bytes())
    assert data[144] == 6 and data[176] == 9  # K's class (double), its data element's type
    data[offset] = value
    path = write(tmp_path, "bad.mat", bytes(data))
    code = (
        "import sys\nfrom markerservo.camera_files import load_camera\n"
        "try:\n    load_camera(sys.argv[1])\nexcept Exception as exc:\n    print(exc)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, f"the reader crashed: {done.returncode} {done.stderr[-300:]}"
    assert f"bad.mat: is not a readable MAT-file ({message})" in done.stdout
