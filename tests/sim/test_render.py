"""Renderer: exact projection of real marker bitmaps, occlusion, clipping, lens models."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from markerservo.camera import CameraModel
from markerservo.markers import Detector
from markerservo.pose import rot_x, rot_y, se3
from markerservo.sim.render import (
    Effects,
    MarkerDecal,
    SceneGeometry,
    apply_effects,
    box_solid,
    marker_corners,
    render_clean,
    render_marker,
    render_planar,
)

FACING = rot_x(math.pi)  # marker z towards the camera, marker y up = image up
GRAY = (128, 128, 128)


def pinhole() -> CameraModel:
    return CameraModel.from_fov(640, 480, 62.2)


def fisheye() -> CameraModel:
    K = np.array([[260.0, 0, 321.3], [0, 259.1, 238.7], [0, 0, 1]])
    return CameraModel(K, np.array([-0.03, 0.012, -0.004, 0.0008]), 640, 480, "fisheye")


def plumb_bob() -> CameraModel:
    K = np.array([[520.0, 0, 318.2], [0, 518.0, 241.9], [0, 0, 1]])
    return CameraModel(K, np.array([-0.28, 0.09, 0.001, -0.0005, 0.0]), 640, 480)


def random_poses(n: int, seed: int, zrange: tuple[float, float]) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        z = rng.uniform(*zrange)
        R = rot_y(rng.uniform(-0.6, 0.6)) @ rot_x(rng.uniform(-0.5, 0.5)) @ FACING
        out.append(se3(R, [rng.uniform(-0.25, 0.25) * z, rng.uniform(-0.18, 0.18) * z, z]))
    return out


def rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


@pytest.mark.parametrize(
    ("make", "zrange"), [(pinhole, (0.4, 1.0)), (fisheye, (0.2, 0.45)), (plumb_bob, (0.4, 0.9))]
)
def test_detector_finds_true_corners(make, zrange) -> None:
    cam = make()
    det = Detector("DICT_5X5_250")
    errs = []
    for k, T in enumerate(random_poses(12, seed=3, zrange=zrange)):
        img = render_marker(cam, T, 17 + k, 0.10)
        found = det.detect(img, camera=cam)  # the lens: edges are fitted undistorted
        assert [d.id for d in found] == [17 + k]
        errs.append(rms(found[0].corners, marker_corners(cam, T, 0.10)))
    assert max(errs) < 0.5, errs


def test_matches_supersampled_reference() -> None:
    """The warp is exact: an 8x supersampled render box-filtered down is the same image."""
    cam = pinhole()
    big = cam.rescale(640 * 8, 480 * 8)
    for T in random_poses(3, seed=5, zrange=(0.5, 1.5)):
        img = render_marker(cam, T, 3, 0.1).astype(np.float64)
        ref = cv2.resize(render_marker(big, T, 3, 0.1), (640, 480), interpolation=cv2.INTER_AREA)
        diff = np.abs(img - ref)
        assert diff.mean() < 0.1
        # Only edge pixels may differ, and never by a whole bit's contrast.
        assert np.percentile(diff, 99.9) < 60


def test_quiet_zone_and_real_bitmap() -> None:
    cam = pinhole()
    T = se3(FACING, [0, 0, 0.5])
    img = render_marker(cam, T, 42, 0.1, background=(0, 0, 255))
    c = marker_corners(cam, T, 0.1)
    x0, y0 = c.min(axis=0)
    # One cell of white quiet zone outside the black border, on a red background.
    cell = (c[1, 0] - c[0, 0]) / 7
    assert (img[int(y0 + 3 * cell), int(x0 - cell / 2)] == 255).all()
    assert (img[int(y0 + 3 * cell), int(x0 + cell / 2)] == 0).all()
    assert tuple(img[int(y0 + 3 * cell), int(x0 - 1.5 * cell)]) == (0, 0, 255)


def test_obstacle_in_front_hides_marker() -> None:
    cam = pinhole()
    T = se3(FACING, [0, 0, 1.0])
    marker = MarkerDecal(5, "DICT_5X5_250", 0.1, T)
    # World = camera frame here: a box spanning z 0.35..0.65 m ahead hides the marker.
    box = box_solid("block", (0.0, 0.0), (0.3, 0.3, 0.3), z0=0.35, color=(0, 0, 200))
    det = Detector("DICT_5X5_250")
    seen = render_clean(cam, np.eye(4), SceneGeometry(GRAY, (), (marker,)))
    assert [d.id for d in det.detect(seen)] == [5]
    # Painter's order must not depend on the list order.
    for items in ((marker, box), (box, marker)):
        hidden = render_clean(cam, np.eye(4), SceneGeometry(GRAY, (), items))
        assert det.detect(hidden) == []
        assert (hidden[240, 320] != 255).any()


def test_marker_behind_camera_not_drawn() -> None:
    cam = pinhole()
    blank = render_clean(cam, np.eye(4), SceneGeometry(GRAY))
    for T in (se3(rot_x(0.0), [0, 0, -1.0]), se3(FACING, [0, 0, -1.0]), se3(FACING, [0, 0, 0.001])):
        img = render_marker(cam, T, 1, 0.1)
        assert np.array_equal(img, blank)


def test_marker_half_outside_is_clipped_not_wrapped() -> None:
    cam = pinhole()
    z = 0.6
    x_edge = (639.5 - cam.cx) / cam.fx * z  # ray through the right image border
    T = se3(FACING, [x_edge, 0.0, z])
    img = render_marker(cam, T, 9, 0.1, background=GRAY)
    c = marker_corners(cam, T, 0.1)
    assert c[:, 0].min() < 639 < c[:, 0].max()
    drawn = np.any(img != 128, axis=2)
    cols = np.nonzero(drawn.any(axis=0))[0]
    assert cols.max() == 639  # reaches the border ...
    assert cols.min() > c[:, 0].min() - 0.2 * (c[1, 0] - c[0, 0])  # ... and nothing wraps
    assert not drawn[:, :300].any()


def test_plane_crossing_the_camera_is_clipped() -> None:
    """A plane passing beside and behind the camera: only its front part is drawn."""
    cam = pinhole()
    tex = np.full((100, 100, 3), 255, np.uint8)
    # A vertical wall to the left, from 1 m behind to 1 m ahead of the camera, facing +x.
    T = se3(np.column_stack([[0, 0, 1.0], [0, -1.0, 0], [1.0, 0, 0]]), [-0.3, 0.0, 0.0])
    img = render_planar(cam, T, tex, (2.0, 0.5))
    drawn = np.any(img != 128, axis=2)
    assert drawn[:, :100].any()  # the front half is visible at the left
    assert not drawn[:, 330:].any()  # nothing wrapped to the right side


def test_effects_are_seeded_and_configurable() -> None:
    cam = pinhole()
    img = render_marker(cam, se3(FACING, [0, 0, 0.6]), 1, 0.1)
    fx = Effects(noise_sigma=3.0, brightness=10, contrast=0.9, gamma=1.1, jpeg_quality=80)
    a = apply_effects(img.copy(), fx, np.random.default_rng(7))
    b = apply_effects(img.copy(), fx, np.random.default_rng(7))
    c = apply_effects(img.copy(), fx, np.random.default_rng(8))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    noise_only = apply_effects(img.copy(), Effects(noise_sigma=3.0), np.random.default_rng(1))
    d = noise_only.astype(float) - img
    mid = (img > 10) & (img < 245)
    assert 2.0 < d[mid].std() < 4.0
    assert Detector().detect(a)[0].id == 1


def chessboard(cols: int, rows: int, px: int) -> np.ndarray:
    """A (cols x rows squares) board with a white margin of one square."""
    board = np.full(((rows + 2) * px, (cols + 2) * px), 255, np.uint8)
    for r in range(rows):
        for c in range(cols):
            if (r + c) % 2 == 0:
                board[(r + 1) * px : (r + 2) * px, (c + 1) * px : (c + 2) * px] = 0
    return board


def test_render_planar_chessboard_at_known_pose() -> None:
    """What the calibration code needs: a board rendered where the model says it is."""
    cam = plumb_bob()
    cols, rows, sq = 9, 6, 0.03  # squares; inner corners 8 x 5
    tex = chessboard(cols, rows, 40)
    width = (cols + 2) * sq
    T = se3(rot_y(0.35) @ rot_x(-0.25) @ FACING, [0.02, -0.01, 0.6])
    img = render_planar(cam, T, tex, width)
    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    ok, found = cv2.findChessboardCornersSB(gray, (cols - 1, rows - 1))
    assert ok
    # Inner corner (i, j) in the plane frame (centred, x right, y up).
    h = (rows + 2) * sq
    pts = np.array(
        [
            [-width / 2 + (i + 2) * sq, h / 2 - (j + 2) * sq, 0.0]
            for j in range(rows - 1)
            for i in range(cols - 1)
        ]
    )
    truth = cam.project(pts @ T[:3, :3].T + T[:3, 3])
    found = found.reshape(-1, 2)
    if np.linalg.norm(found[0] - truth[0]) > np.linalg.norm(found[0] - truth[-1]):
        found = found[::-1]  # the detector may start from the other end
    assert rms(found, truth) < 0.15


def test_close_marker_pose_is_refined() -> None:
    """Corners the detector gave in closed loop (chase_moving, marker 0.18 m away): IPPE's
    closed form alone is 2 px off on them; the LM-refined pose (pose.estimate_pose) is not,
    so Perception no longer drops the marker at the chase's goal distance."""
    from markerservo.markers import Detection
    from markerservo.pose import estimate_pose

    cam = pinhole()
    corners = np.array(
        [
            [189.55618286132812, 94.55976867675781],
            [480.97149658203125, 92.70674896240234],
            [480.9481201171875, 386.28485107421875],
            [189.55445861816406, 384.43896484375],
        ]
    )
    pose = estimate_pose(Detection(0, "DICT_5X5_250", corners), cam, 0.1)
    assert pose.reprojection_error_px < 0.5
    # And on exact corners of a rendered close marker the pose is the true one.
    T = se3(rot_y(-0.0767) @ FACING, [0.013, 0.0, 0.1292])
    found = Detector().detect(render_marker(cam, T, 0, 0.1))
    assert rms(found[0].corners, marker_corners(cam, T, 0.1)) < 0.5
    exact = estimate_pose(Detection(0, "DICT_5X5_250", marker_corners(cam, T, 0.1)), cam, 0.1)
    assert np.allclose(exact.T_cam_marker, T, atol=1e-6)
