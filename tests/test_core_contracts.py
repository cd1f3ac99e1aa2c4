"""The contracts every layer relies on: camera geometry, dictionary names, pose frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError
from markerservo.markers import DICTIONARY_NAMES, canonical_dictionary_name
from markerservo.pose import DEFAULT_T_BASE_CAM, MarkerSizes, se3


@pytest.mark.parametrize(
    "model,dist",
    [("plumb_bob", [0.1, -0.05, 0.001, 0.002, 0.01]), ("fisheye", [0.1, 0.01, -0.01, 0.002])],
)
def test_project_unproject_round_trip(model: str, dist: list[float]) -> None:
    cam = CameraModel(np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]), dist, 640, 480, model)  # type: ignore[arg-type]
    pts = np.array([[0.3, 0.2, 1.0], [-0.5, 0.4, 1.2], [0.0, 0.0, 2.0]])
    back = cam.unproject(cam.project(pts), pts[:, 2])
    assert np.allclose(back, pts, atol=1e-8)


def test_point_behind_camera_projects_to_nan() -> None:
    cam = CameraModel.from_fov(640, 480, 60)
    assert np.all(np.isnan(cam.project([[0.0, 0.0, -1.0]])))


def test_from_fov_matches_the_tangent_formula() -> None:
    cam = CameraModel.from_fov(640, 480, 90)
    assert cam.fx == pytest.approx(320.0)
    assert cam.fy == pytest.approx(320.0)
    assert (cam.cx, cam.cy) == (319.5, 239.5)


@pytest.mark.parametrize(
    "K",
    [
        np.eye(3)[:1],
        np.array([[np.nan, 0, 1], [0, 1, 1], [0, 0, 1]]),
        np.array([[-5.0, 0, 1], [0, 5, 1], [0, 0, 1]]),
    ],
)
def test_bad_intrinsics_are_rejected(K: np.ndarray) -> None:
    with pytest.raises(MarkerServoError):
        CameraModel(K)


def test_rescale_keeps_the_field_of_view() -> None:
    cam = CameraModel.from_fov(640, 480, 70)
    half = cam.rescale(320, 240)
    assert half.fx == pytest.approx(cam.fx / 2)
    assert half.cx == pytest.approx((cam.cx + 0.5) / 2 - 0.5)


@pytest.mark.parametrize("name", ["DICT_5X5_250", "5X5_250", "5x5_250", "dict_5x5_250"])
def test_dictionary_spellings(name: str) -> None:
    assert canonical_dictionary_name(name) == "DICT_5X5_250"


def test_apriltag_spellings() -> None:
    for n in ("apriltag_36h11", "DICT_APRILTAG_36h11", "DICT_APRILTAG_36H11", "tag36h11"):
        assert canonical_dictionary_name(n) == "DICT_APRILTAG_36h11"


def test_unknown_dictionary_lists_valid_names() -> None:
    with pytest.raises(MarkerServoError, match="DICT_ARUCO_ORIGINAL"):
        canonical_dictionary_name("5X5_9999")
    assert "DICT_ARUCO_ORIGINAL" in DICTIONARY_NAMES


def test_default_camera_mount_reduces_to_seed_000_mapping() -> None:
    # Seed 000 eqs. (2)-(3): x_R = t_z, y_R = -t_x for a forward camera at the base origin.
    T_cam_marker = se3(None, [0.3, -0.1, 1.5])
    T_base_marker = DEFAULT_T_BASE_CAM @ T_cam_marker
    assert T_base_marker[0, 3] == pytest.approx(1.5)
    assert T_base_marker[1, 3] == pytest.approx(-0.3)
    assert math.atan2(T_base_marker[1, 3], T_base_marker[0, 3]) == pytest.approx(
        math.atan2(-0.3, 1.5)
    )


def test_marker_sizes_by_id_and_range() -> None:
    s = MarkerSizes.parse("0.1,74=0.15,55-57=0.04")
    assert (s.size_for(1), s.size_for(74), s.size_for(56)) == (0.1, 0.15, 0.04)
    with pytest.raises(MarkerServoError):
        MarkerSizes.parse("0.1,x=3")
    with pytest.raises(MarkerServoError):
        MarkerSizes(-1.0)


def test_marker_size_default_with_overrides() -> None:
    s = MarkerSizes.with_overrides(0.1, "74=0.15,55-57=0.04")
    assert (s.size_for(1), s.size_for(74), s.size_for(55)) == (0.1, 0.15, 0.04)
    assert MarkerSizes.with_overrides(0.1, "0.2,74=0.15").size_for(3) == 0.2  # a bare number wins
    assert MarkerSizes.with_overrides(0.08).size_for(9) == 0.08
