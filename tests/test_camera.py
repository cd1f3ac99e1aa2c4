"""CameraModel: projection round trips, field of view, rejected intrinsics, rescaling."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from markerservo.camera import CameraModel, ImageSizeWarning, principal_point_problem
from markerservo.errors import CameraFileError, MarkerServoError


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


K_SMALL = np.array([[100.0, 0, 79.5], [0, 100, 59.5], [0, 0, 1]])


def test_for_image_without_size_takes_the_images_and_warns_once() -> None:
    cam = CameraModel(K_SMALL, name="front")
    with pytest.warns(ImageSizeWarning, match=r"'front' has no image size; assuming 160x120"):
        sized = cam.for_image(160, 120, "frame.png")
    assert sized.size == (160, 120) and cam.width is None  # the model itself is unchanged
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a second warning would raise here
        assert cam.for_image(160, 120, "frame.png") is sized
    with pytest.warns(ImageSizeWarning, match="assuming 320x240"):  # another size: said again
        cam.for_image(320, 240)


def test_for_image_with_size_must_match() -> None:
    cam = CameraModel(K_SMALL, width=160, height=120)
    assert cam.for_image(160, 120) is cam
    with pytest.raises(
        CameraFileError, match=r"a\.png is 320x240 but the camera was calibrated at 160x120"
    ):
        cam.for_image(320, 240, "a.png")


def test_for_image_refuses_a_principal_point_outside_the_image() -> None:
    with (
        pytest.raises(
            CameraFileError, match=r"principal point \(79\.5, 59\.5\) lies outside the 60x40"
        ),
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("ignore", ImageSizeWarning)
        CameraModel(K_SMALL).for_image(60, 40, "small.png")


@pytest.mark.parametrize(
    ("cx", "cy", "inside"),
    [
        (-0.5, -0.5, True),
        (159.5, 119.5, True),
        (-0.6, 50, False),
        (160.0, 50, False),
        (80, 120, False),
    ],
)
def test_principal_point_bounds_are_the_pixel_edges(cx: float, cy: float, inside: bool) -> None:
    K = np.array([[100.0, 0, cx], [0, 100, cy], [0, 0, 1]])
    assert (principal_point_problem(K, 160, 120) is None) == inside


def test_undistort_image_leaves_a_model_without_size_unsized() -> None:
    cam = CameraModel(K_SMALL, np.array([0.1, 0.0, 0.0, 0.0, 0.0]))
    with pytest.warns(ImageSizeWarning):
        out = cam.undistort_image(np.zeros((120, 160), np.uint8))
    assert out.shape == (120, 160) and cam.width is None and cam.height is None


def test_to_dict_carries_the_name() -> None:
    assert CameraModel(K_SMALL, name="left").to_dict()["name"] == "left"
