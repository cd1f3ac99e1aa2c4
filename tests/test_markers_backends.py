"""Detector back ends: OpenCV and AprilTag 3 (pupil-apriltags) behind the one Detector API.

Corners must mean the same whichever back end found them (TL, TR, BR, BL as OpenCV orders
them, OpenCV's pixel centres); "auto" takes its choice from the one table in markers.py;
pupil-apriltags' destruction crash must not come back.
"""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from markerservo.apriltag3 import FAMILIES, AprilTagOptions, to_opencv_corners
from markerservo.bench.common import facing_pose, render, robot_camera, true_corners
from markerservo.errors import MarkerServoError
from markerservo.markers import (
    AUTO_BACKEND,
    BACKENDS,
    DICTIONARY_NAMES,
    Detector,
    canonical_dictionary_name,
    marker_image,
    resolve_backend,
)

CAM = robot_camera()


def _scene(dictionary: str, marker_id: int, roll: float) -> tuple[np.ndarray, np.ndarray]:
    """A 0.1 m marker 0.6 m away, tilted, turned in-plane by ``roll``; image and true corners."""
    T = facing_pose(0.04, -0.03, 0.6, yaw=0.3, pitch=-0.2, roll=roll)
    return render(CAM, T, marker_id, 0.1, dictionary), true_corners(CAM, T, 0.1)


@pytest.mark.parametrize(
    ("dictionary", "marker_id", "roll"),
    [
        ("DICT_APRILTAG_36h11", 22, 0.0),
        ("DICT_APRILTAG_36h11", 22, 0.6),
        ("DICT_APRILTAG_36h11", 317, 2.0),
        ("DICT_APRILTAG_36h11", 5, -2.6),
        ("DICT_APRILTAG_36h11", 5, math.pi),
        ("DICT_APRILTAG_25h9", 7, 1.2),
        ("DICT_APRILTAG_16h5", 3, -0.9),
    ],
)
def test_both_back_ends_give_the_same_corners_in_the_same_order(
    dictionary: str, marker_id: int, roll: float
) -> None:
    img, truth = _scene(dictionary, marker_id, roll)
    (cv,) = Detector(dictionary, backend="opencv").detect(img)
    (at,) = Detector(dictionary, backend="apriltag3").detect(img)
    assert (cv.id, cv.dictionary) == (at.id, at.dictionary) == (marker_id, dictionary)
    # Same corner, same index: each pair within 1 px (the edge is ~90 px, so any other
    # order, a rotation by a quarter turn or a mirror, is tens of pixels off).
    assert np.max(np.linalg.norm(at.corners - cv.corners, axis=1)) < 1.0
    assert np.max(np.linalg.norm(at.corners - truth, axis=1)) < 1.0
    # ... and the same pixel-centre convention: AprilTag's raw corners sit +0.5 px off.
    assert np.all(np.abs(np.mean(at.corners - truth, axis=0)) < 0.2)
    assert np.allclose(at.center, cv.center, atol=1.0)


def test_the_corner_conversion_is_a_fixed_permutation_and_half_pixel_shift() -> None:
    p = np.array([[10.5, 0.5], [0.5, 0.5], [0.5, 10.5], [10.5, 10.5]])  # TR TL BL BR, +0.5
    assert to_opencv_corners(p).tolist() == [[0, 0], [10, 0], [10, 10], [0, 10]]


def test_edge_refinement_applies_to_apriltag3_corners() -> None:
    img, truth = _scene("DICT_APRILTAG_36h11", 22, 0.6)
    (raw,) = Detector("apriltag_36h11", backend="apriltag3", refine_edges=False).detect(img)
    (fit,) = Detector("apriltag_36h11", backend="apriltag3", refine_edges=True).detect(img)
    assert not np.array_equal(raw.corners, fit.corners)  # refined, not the fallback
    assert np.max(np.linalg.norm(fit.corners - truth, axis=1)) < 0.3


def _two_tags() -> np.ndarray:
    a = render(CAM, facing_pose(-0.12, 0.0, 0.7), 40, 0.1, "DICT_APRILTAG_36h11")
    b = render(CAM, facing_pose(0.12, 0.0, 0.7, roll=1.0), 9, 0.1, "DICT_APRILTAG_36h11")
    return np.minimum(a, b)  # both on the same grey background: the darker pixel wins


def test_id_filter_works_on_apriltag3() -> None:
    img = _two_tags()
    assert [d.id for d in Detector("tag36h11", backend="apriltag3").detect(img)] == [9, 40]
    assert [d.id for d in Detector("tag36h11", backend="apriltag3", ids=[40, 3]).detect(img)] == [
        40
    ]
    assert Detector("tag36h11", backend="apriltag3", ids=[]).detect(img) == []


def test_mixed_auto_runs_each_dictionary_on_its_back_end_and_merges(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    img = np.minimum(
        _two_tags(), render(CAM, facing_pose(0.0, 0.12, 0.7), 74, 0.08, "DICT_5X5_250")
    )
    dicts = ["apriltag_36h11", "5X5_250"]
    monkeypatch.setitem(AUTO_BACKEND, "DICT_APRILTAG_36h11", "apriltag3")
    mixed = Detector(dicts)
    assert mixed.backends == {"DICT_APRILTAG_36h11": "apriltag3", "DICT_5X5_250": "opencv"}
    ref = Detector(dicts, backend="opencv")
    assert set(ref.backends.values()) == {"opencv"}
    got, want = mixed.detect(img), ref.detect(img)
    # sorted by (dictionary order, id), as with one back end
    assert [(d.dictionary, d.id) for d in got] == [
        ("DICT_APRILTAG_36h11", 9),
        ("DICT_APRILTAG_36h11", 40),
        ("DICT_5X5_250", 74),
    ]
    assert [(d.dictionary, d.id) for d in want] == [(d.dictionary, d.id) for d in got]
    for g, w in zip(got, want, strict=True):
        assert np.max(np.linalg.norm(g.corners - w.corners, axis=1)) < 1.0
    assert [d.id for d in Detector(dicts, ids=[40, 74]).detect(img)] == [40, 74]


def test_auto_takes_its_choice_from_the_one_table() -> None:
    for name, backend in AUTO_BACKEND.items():
        assert canonical_dictionary_name(name) == name
        assert backend in ("opencv", "apriltag3")
        assert backend == "opencv" or name in FAMILIES  # AprilTag 3 only where it decodes
    for name in DICTIONARY_NAMES:
        assert resolve_backend("auto", name) == AUTO_BACKEND.get(name, "opencv")
    det = Detector([*FAMILIES, "DICT_4X4_50"])
    assert det.backends == {n: AUTO_BACKEND.get(n, "opencv") for n in det.names}
    assert Detector("4X4_50").backends == {"DICT_4X4_50": "opencv"}  # default backend: auto


def test_explicit_back_ends_and_bad_values() -> None:
    assert resolve_backend("opencv", "tag36h11") == "opencv"
    assert resolve_backend("apriltag3", "tag25h9") == "apriltag3"
    assert resolve_backend("auto", "apriltag_36h10") == "opencv"  # AprilTag 3 has no 36h10
    for bad in ("bogus", "OpenCV", "", None):
        with pytest.raises(MarkerServoError, match="auto, opencv, apriltag3") as exc:
            Detector("5X5_250", backend=bad)  # type: ignore[arg-type]
        assert "\n" not in str(exc.value)
    assert BACKENDS == ("auto", "opencv", "apriltag3")
    for name, canonical in (("5X5_250", "DICT_5X5_250"), ("apriltag_36h10", "DICT_APRILTAG_36h10")):
        with pytest.raises(MarkerServoError, match="use backend opencv or auto") as exc:
            Detector(["tag36h11", name], backend="apriltag3")
        assert canonical in str(exc.value)


def test_apriltag_options_are_checked_and_reach_the_c_detector() -> None:
    for bad in (
        {"max_hamming": 3},
        {"max_hamming": -1},
        {"quad_decimate": 0.5},
        {"quad_decimate": math.nan},
        {"nthreads": 0},
        {"nthreads": 1.5},
        {"decode_sharpening": -0.1},
        {"quad_sigma": math.inf},
    ):
        with pytest.raises(MarkerServoError, match=next(iter(bad))):
            AprilTagOptions(**bad)  # type: ignore[arg-type]
    with pytest.raises(MarkerServoError, match="AprilTagOptions"):
        Detector("tag36h11", backend="apriltag3", apriltag={"nthreads": 2})  # type: ignore[arg-type]
    opts = AprilTagOptions(quad_decimate=1.5, quad_sigma=0.8, nthreads=2, decode_sharpening=0.4)
    det = Detector("tag36h11", backend="apriltag3", apriltag=opts)
    c = det._at3["DICT_APRILTAG_36h11"]._det.tag_detector_ptr.contents
    assert (c.quad_decimate, c.nthreads, c.refine_edges) == (1.5, 2, 1)
    assert c.quad_sigma == pytest.approx(0.8)
    # pupil-apriltags itself would store int(0.4) = 0 here
    assert c.decode_sharpening == pytest.approx(0.4)


def test_max_hamming_drops_detections_with_corrected_bits() -> None:
    """A tag with one data cell painted over decodes with 1 corrected bit."""
    ppb = 12
    bmp = marker_image("DICT_APRILTAG_36h11", 5, pixels_per_bit=ppb)
    r, c = 3, 4  # a data cell (the black border is row/col 0 and 7)
    cell = bmp[r * ppb : (r + 1) * ppb, c * ppb : (c + 1) * ppb]
    cell[...] = 255 - cell
    img = np.full((200, 200), 128, np.uint8)
    tag = np.pad(bmp, 2 * ppb, constant_values=255)
    img[20 : 20 + tag.shape[0], 30 : 30 + tag.shape[1]] = tag
    at3 = Detector("tag36h11", backend="apriltag3")
    assert [d.id for d in at3.detect(img)] == [5]  # default: keep what AprilTag 3 returns
    strict = Detector("tag36h11", backend="apriltag3", apriltag=AprilTagOptions(max_hamming=0))
    assert strict.detect(img) == []
    img[20 : 20 + tag.shape[0], 30 : 30 + tag.shape[1]] = np.pad(
        marker_image("DICT_APRILTAG_36h11", 5, pixels_per_bit=ppb), 2 * ppb, constant_values=255
    )
    assert [d.id for d in strict.detect(img)] == [5]  # the intact tag passes


def test_many_apriltag3_detectors_are_created_and_dropped_without_a_crash() -> None:
    """pupil-apriltags 1.0.4 frees its families before the detector and aborts at random
    when detectors are collected; ours must survive many of them, in a fresh process."""
    code = textwrap.dedent(
        """
        import gc
        import numpy as np
        from markerservo.bench.common import facing_pose, render, robot_camera
        from markerservo.markers import Detector
        img = render(robot_camera(), facing_pose(0.0, 0.0, 0.6), 11, 0.1, "DICT_APRILTAG_36h11")
        found = 0
        for k in range(50):
            det = Detector(["tag36h11", "tag25h9", "tag16h5"][k % 3], backend="apriltag3")
            found += sum(d.id == 11 for d in det.detect(img))
            det.detect(np.full((120, 160), 128, np.uint8))
            del det
            if k % 5 == 0:
                gc.collect()
        print("found", found)
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split() == ["found", "17"]  # every tag36h11 detector found the tag
