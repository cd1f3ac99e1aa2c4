"""CameraModel: projection round trips, field of view, rejected intrinsics, rescaling."""

from __future__ import annotations

import numpy as np
import pytest

from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError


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
