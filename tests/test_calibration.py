"""Calibration on images the simulator renders through known cameras (issue: fx, fy, cx, cy
within 0.5 % and the distortion close to the truth, for plumb_bob and fisheye)."""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import cv2
import numpy as np
import pytest

from markerservo.boards import BoardSpec
from markerservo.calibration import (
    CalibrationResult,
    calibrate,
    edge_blur_px,
    find_corners,
)
from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError
from markerservo.sim.calibration_views import board_views
from markerservo.sim.render import Effects, apply_effects

PLUMB_BOB = CameraModel(
    np.array([[500.0, 0.0, 322.5], [0.0, 498.0, 237.3], [0.0, 0.0, 1.0]]),
    np.array([-0.2, 0.05, 0.001, -0.0005, 0.0]),
    640,
    480,
    name="truth",
)
FISHEYE = CameraModel(
    np.array([[260.0, 0.0, 321.3], [0.0, 259.1, 238.7], [0.0, 0.0, 1.0]]),
    np.array([0.05, -0.01, 0.002, 0.0]),
    640,
    480,
    "fisheye",
    name="truth",
)
CAMERAS = {"plumb_bob": PLUMB_BOB, "fisheye": FISHEYE}
CHESSBOARD = BoardSpec.chessboard((8, 6), 0.025)  # 9 x 7 squares, 225 x 175 mm
CHARUCO = BoardSpec.charuco((7, 5), 0.04, 0.03, "DICT_5X5_100")
BOARDS = {"chessboard": CHESSBOARD, "charuco": CHARUCO}
DEPTHS = {  # board distances (m) at which it spans roughly a third to a half of the image
    ("plumb_bob", "chessboard"): (0.35, 0.7),
    ("plumb_bob", "charuco"): (0.4, 0.8),
    ("fisheye", "chessboard"): (0.18, 0.4),
    ("fisheye", "charuco"): (0.2, 0.45),
}


@cache
def rendered_views(
    model: str, kind: str, n: int = 18, seed: int = 1
) -> tuple[tuple[str, np.ndarray], ...]:
    """``n`` seeded views of the board (markerservo.sim.calibration_views.board_views)."""
    return tuple(board_views(CAMERAS[model], BOARDS[kind], n, seed, DEPTHS[(model, kind)]))


@cache
def calibrated(model: str, kind: str) -> CalibrationResult:
    return calibrate(rendered_views(model, kind), BOARDS[kind], model)  # type: ignore[arg-type]


def lens_disagreement_px(
    found: CameraModel, truth: CameraModel, result: CalibrationResult
) -> tuple[float, float]:
    """How the two models map the same rays, over a grid of pixels inside the area the
    calibration saw: (length of the mean shift, largest deviation from that shift) in px.

    The shift is the principal point's error (bounded by the 0.5 % on cx, cy: ~1.6 px);
    what remains is the difference in the shape of the distortion.
    """
    seen = np.vstack([v.image_points for v in result.views]).astype(np.float32)
    hull = cv2.convexHull(seen)
    uu, vv = np.meshgrid(np.linspace(0, 639, 33), np.linspace(0, 479, 25))
    px = np.column_stack([uu.ravel(), vv.ravel()])
    inside = np.array([cv2.pointPolygonTest(hull, (float(u), float(v)), False) >= 0 for u, v in px])
    assert inside.mean() > 0.3  # the poses spread over a good part of the image
    d = found.project(truth.unproject(px[inside], 1.0)) - px[inside]
    shift = d.mean(axis=0)
    return float(np.linalg.norm(shift)), float(np.linalg.norm(d - shift, axis=1).max())


@pytest.mark.parametrize(
    ("model", "kind", "shape_tol_px"),
    [
        ("plumb_bob", "chessboard", 0.5),
        ("fisheye", "chessboard", 0.5),
        ("plumb_bob", "charuco", 0.75),  # ChArUco corners: ~0.07 px less accurate here
        ("fisheye", "charuco", 0.75),
    ],
)
def test_recovers_the_rendering_camera(model: str, kind: str, shape_tol_px: float) -> None:
    truth = CAMERAS[model]
    result = calibrated(model, kind)
    cam = result.camera
    assert cam.model == model and cam.size == truth.size
    for name in ("fx", "fy", "cx", "cy"):
        got, want = getattr(cam, name), getattr(truth, name)
        assert abs(got - want) / want < 0.005, (name, got, want)
    assert abs(cam.dist[0] - truth.dist[0]) < 0.02  # k1
    shift, shape = lens_disagreement_px(cam, truth, result)
    assert shift < 1.5 and shape < shape_tol_px
    assert result.rms_px < 0.3
    assert all(e < 1.0 for _, e in result.per_image)
    assert len(result.per_image) >= 16  # at most a few views dropped as outliers
    dropped = sum(v.dropped for v in result.views)  # single ChArUco corners left out
    assert dropped == 0 if kind == "chessboard" else dropped < 0.05 * 18 * CHARUCO.corner_count
    assert all(r.startswith("reprojection outlier") for _, r in result.rejected)


@pytest.mark.parametrize(("model", "kind"), [("plumb_bob", "chessboard"), ("fisheye", "charuco")])
def test_sensor_noise_jpeg_and_dim_light(model: str, kind: str) -> None:
    fx = Effects(noise_sigma=3.0, jpeg_quality=90, brightness=-10, contrast=0.8)
    rng = np.random.default_rng(0)
    views = [(n, apply_effects(img.copy(), fx, rng)) for n, img in rendered_views(model, kind)]
    result = calibrate(views, BOARDS[kind], model)  # type: ignore[arg-type]
    truth = CAMERAS[model]
    for name in ("fx", "fy", "cx", "cy"):
        got, want = getattr(result.camera, name), getattr(truth, name)
        assert abs(got - want) / want < 0.005, (name, got, want)
    assert result.rms_px < 0.15 and len(result.per_image) >= 14


def test_rejects_blurred_duplicate_and_empty_views() -> None:
    views = list(rendered_views("plumb_bob", "chessboard"))
    blurred = cv2.GaussianBlur(views[2][1], (0, 0), 3.0)
    empty = np.full((480, 640, 3), 128, np.uint8)
    other_size = cv2.resize(views[4][1], (320, 240))
    extra = [
        ("blurred.png", blurred),
        ("again.png", views[5][1].copy()),
        ("wall.png", empty),
        ("small.png", other_size),
        ("float.exr", views[6][1].astype(np.float32)),
        ("deep.png", views[7][1].astype(np.uint16) * 257),  # 16-bit: used like 8-bit
    ]
    result = calibrate([*views[:8], *extra, *views[8:]], CHESSBOARD, "plumb_bob")
    reasons = dict(result.rejected)
    assert reasons["blurred.png"].startswith("blurred")
    assert reasons["again.png"] == "duplicate of view05.png (board in nearly the same place)"
    assert reasons["wall.png"] == "board not found (no 8x6 chessboard)"
    assert "320x240" in reasons["small.png"]
    assert "dtype" in reasons["float.exr"]
    assert reasons["deep.png"] == "duplicate of view07.png (board in nearly the same place)"
    used = [n for n, _ in result.per_image]
    assert "blurred.png" not in used and "view05.png" in used
    # ChArUco: the blurred view loses its markers; the reason says it is blurred.
    ch = list(rendered_views("plumb_bob", "charuco"))
    res = calibrate([*ch, ("blurred.png", cv2.GaussianBlur(ch[0][1], (0, 0), 3.0))], CHARUCO)
    assert dict(res.rejected)["blurred.png"].startswith("blurred")


def test_too_few_views_say_which_and_why() -> None:
    views = list(rendered_views("plumb_bob", "chessboard"))[:3]
    empty = np.full((480, 640), 200, np.uint8)
    with pytest.raises(MarkerServoError) as exc:
        calibrate([*views, ("wall.png", empty), ("copy.png", views[0][1])], CHESSBOARD)
    msg = str(exc.value)
    assert "only 3 usable view(s)" in msg and "at least 5" in msg
    assert "wall.png: board not found" in msg and "copy.png: duplicate of view00.png" in msg


def test_blur_measure_is_in_pixels() -> None:
    img = cv2.cvtColor(rendered_views("plumb_bob", "chessboard")[0][1], cv2.COLOR_BGR2GRAY)
    found = find_corners(img, CHESSBOARD)
    assert not isinstance(found, str)
    pts = found[0]
    sharp = edge_blur_px(img, pts)
    assert sharp < 3.0
    for sigma in (2.0, 3.0):  # a Gaussian's 10-90 % rise is 2.563 sigma
        b = edge_blur_px(cv2.GaussianBlur(img, (0, 0), sigma), pts)
        assert b == pytest.approx(2.563 * math.hypot(sigma, sharp / 2.563), rel=0.15)
    assert math.isnan(edge_blur_px(np.full((100, 100), 90, np.uint8)))


def test_find_corners_reasons() -> None:
    img = rendered_views("plumb_bob", "charuco")[3][1]
    found = find_corners(img, CHARUCO)
    assert not isinstance(found, str)
    assert len(found[0]) == CHARUCO.corner_count == 24
    assert found[1].shape == (24, 3) and np.all(found[1][:, 2] == 0)
    # Only the leftmost column of corners left: too few corners.
    cut = img.copy()
    xs = found[0][:, 0]
    cut[:, int(np.sort(xs)[5]) + 3 :] = 128
    reason = find_corners(cut, CHARUCO)
    assert isinstance(reason, str) and (
        reason.startswith("too few corners") or reason.startswith("corners are collinear")
    )
    other = BoardSpec.chessboard((5, 4), 0.02)
    assert find_corners(img, other) == "board not found (no 5x4 chessboard)"


def test_result_saves_as_ros_camera_info(tmp_path: Path) -> None:
    for model in ("plumb_bob", "fisheye"):
        cam = calibrated(model, "chessboard").camera
        path = tmp_path / f"{model}.yaml"
        cam.save(path)
        text = path.read_text()
        assert "image_width: 640" in text and "camera_matrix:" in text
        assert f"distortion_model: {'plumb_bob' if model == 'plumb_bob' else 'equidistant'}" in text
        back = CameraModel.load(path)
        assert back.model == model and back.size == (640, 480)
        np.testing.assert_array_equal(back.K, cam.K)
        np.testing.assert_array_equal(back.dist, cam.dist)


def test_coverage_image_marks_seen_cells() -> None:
    result = calibrated("plumb_bob", "chessboard")
    cov = result.coverage
    assert cov.shape == (480, 640, 3) and cov.dtype == np.uint8
    assert 0.3 < result.coverage_fraction <= 1.0
    # Every corner is drawn; the last view is drawn on top of the others.
    for x, y in np.round(result.views[-1].image_points).astype(int):
        assert cov[y - 1 : y + 2, x - 1 : x + 2].max() > 200
    # Grid cells: green where corners were seen, red where none were.
    seen = np.vstack([v.image_points for v in result.views])
    cells = np.zeros((6, 8), bool)
    cells[(seen[:, 1] / 80).astype(int), (seen[:, 0] / 80).astype(int)] = True
    assert result.coverage_fraction == pytest.approx(cells.mean())
    for r in range(6):
        for c in range(8):
            _, g, red = np.median(
                cov[r * 80 + 5 : r * 80 + 75, c * 80 + 5 : c * 80 + 75], axis=(0, 1)
            )
            assert (g > red) if cells[r, c] else (red > g), (r, c)


def test_large_images_are_searched_downscaled_and_refined_at_full_size() -> None:
    """A 4000x3000 photo: found (full-size detectors miss squares of ~100s of px) and the
    corners agree with those of the 640x480 original, scaled."""
    small = cv2.cvtColor(rendered_views("plumb_bob", "chessboard")[1][1], cv2.COLOR_BGR2GRAY)
    ref = find_corners(small, CHESSBOARD)
    big = cv2.resize(small, (4000, 3000), interpolation=cv2.INTER_CUBIC)
    found = find_corners(big, CHESSBOARD)
    assert not isinstance(ref, str) and not isinstance(found, str)
    s = 4000 / 640
    assert np.abs(found[0] - ((ref[0] + 0.5) * s - 0.5)).max() < 0.15 * s
