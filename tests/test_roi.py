"""Second look at small markers: rejected candidates re-read in upsampled crops."""

from __future__ import annotations

import numpy as np
import pytest

from markerservo.markers import Detector
from markerservo.roi import SmallMarkerPass, second_look
from tests.synthetic import Placed, pose_facing, render, test_camera, true_corners

CAM = test_camera()


def _far_tag(dictionary: str, marker_id: int, z: float, seed: int) -> tuple[np.ndarray, Placed]:
    """A 10 cm marker z metres away (f = 500 px: 50/z px a side), noise, a little blur."""
    import cv2

    rng = np.random.default_rng(seed)
    T = pose_facing(rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3), z,
                    roll=rng.uniform(-3, 3), yaw=rng.uniform(-0.5, 0.5))  # fmt: skip
    m = Placed(dictionary, marker_id, 0.1, T)
    img = render([m], CAM, noise_sigma=4.0, seed=seed)
    return cv2.GaussianBlur(img, (0, 0), 0.8), m


@pytest.mark.parametrize(
    "dictionary,marker_id,z,first_at_most,second_at_least",
    [
        ("DICT_APRILTAG_36h11", 5, 3.5, 15, 18),  # 14 px a side
        ("DICT_APRILTAG_36h11", 5, 4.0, 6, 12),  # 12 px
        ("DICT_5X5_250", 7, 3.5, 15, 19),
        ("DICT_5X5_250", 7, 4.0, 8, 14),
    ],
)
def test_small_far_tags_are_found_in_the_second_look(
    dictionary: str, marker_id: int, z: float, first_at_most: int, second_at_least: int
) -> None:
    plain = Detector(dictionary, small_markers=None)
    full = Detector(dictionary)
    first = second = 0
    for seed in range(20):
        img, m = _far_tag(dictionary, marker_id, z, seed)
        first += [d.id for d in plain.detect(img, "gray")] == [marker_id]
        found = full.detect(img, "gray")
        assert {d.id for d in found} <= {marker_id}  # never a false id
        if found:
            second += 1
            # the crop's corners come back to the right place in the full image
            err = np.linalg.norm(found[0].corners - true_corners(CAM, m), axis=1).max()
            assert err < 0.6
    assert first <= first_at_most
    assert second >= second_at_least


def test_plain_dark_squares_are_not_cropped() -> None:
    """A chessboard's fields are square candidates with nothing inside: no second look."""
    board = np.kron((np.indices((12, 16)).sum(axis=0) % 2).astype(np.uint8), np.ones((24, 24)))
    img = np.full((480, 640), 200, np.uint8)
    img[24:24 + 288, 64:64 + 384] = np.where(board > 0, 230, 30)
    calls = []
    det = Detector("DICT_5X5_250")
    assert det.detect(img, "gray") == []
    quads = [np.array([[x, y], [x + 24, y], [x + 24, y + 24], [x, y + 24]], np.float32)
             for x in range(64, 448, 48) for y in range(24, 312, 48)]  # fmt: skip
    out = second_look(img, lambda crop: calls.append(crop) or [], [], quads, 7, SmallMarkerPass())
    assert out == [] and calls == []


def test_crops_are_bounded_per_frame() -> None:
    img = np.random.default_rng(0).integers(0, 255, (480, 640)).astype(np.uint8)
    quads = [np.array([[x, 100], [x + 20, 100], [x + 20, 120], [x, 120]], np.float32)
             for x in range(10, 600, 30)]  # fmt: skip
    calls: list[np.ndarray] = []
    second_look(img, lambda crop: calls.append(crop) or [], [], quads, 7, SmallMarkerPass())
    assert len(calls) == SmallMarkerPass().max_crops
    assert all(c.shape[0] >= 2 * 20 for c in calls)  # upsampled at least 2x
