"""Detection on regions of interest (markerservo.roi_tracking) on rendered frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from markerservo.errors import MarkerServoError
from markerservo.markers import Detection, Detector
from markerservo.messages import Command
from markerservo.roi_tracking import (
    RoiConfig,
    RoiDetector,
    RoiState,
    plan_regions,
    region_min_perimeters,
)
from markerservo.sim import MarkerSpec, World, load_scene, upright_pose


def _world(markers: list[MarkerSpec], x: float = -1.0) -> World:
    scene = load_scene("chase")
    scene.robots[0].x, scene.robots[0].y, scene.robots[0].theta = x, 0.0, 0.0
    scene.markers = markers
    return World(scene, seed=0)


def _by_key(dets: list[Detection]) -> dict[tuple[str, int], Detection]:
    return {(d.dictionary, d.id): d for d in dets}


def _turning_frames(world: World, n: int, w: float = 0.6) -> list[np.ndarray]:
    """Frames of the robot turning in place (the markers slide across the image)."""
    out: list[np.ndarray] = []
    while len(out) < n:
        sim = world.step(Command(0.0, 0.0, w))
        img = sim.images.get(world.primary_camera)
        if img is not None:
            out.append(img.copy())
    return out


def _two_markers(dictionary: str = "DICT_5X5_250") -> list[MarkerSpec]:
    """Two markers near the robot and a far one (~20 px: a 3x3 sub-pixel window, where
    cornerSubPix is most sensitive to where it starts)."""
    return [
        MarkerSpec(3, 0.10, upright_pose(0.2, 0.25, 0.12, math.pi), dictionary),
        MarkerSpec(7, 0.10, upright_pose(0.6, -0.3, 0.12, math.pi), dictionary),
        MarkerSpec(9, 0.08, upright_pose(1.8, 0.1, 0.12, math.pi), dictionary),
    ]


@pytest.mark.parametrize("gray", [False, True])
def test_region_corners_equal_full_frame_corners(gray: bool) -> None:
    world = _world(_two_markers())
    det = Detector("DICT_5X5_250")
    roi = RoiDetector(det, RoiConfig(full_every=1000))
    frames = _turning_frames(world, 12, w=0.4)
    if gray:
        frames = [np.ascontiguousarray(f.mean(axis=2).astype(np.uint8)) for f in frames]
    compared = 0
    for img in frames:
        got = _by_key(roi.detect(img, "gray" if gray else "bgr"))
        want = _by_key(det.detect(img, "gray" if gray else "bgr"))
        assert set(got) == set(want)
        for k, d in want.items():  # the same OpenCV calls on the same pixels: exactly
            np.testing.assert_array_equal(got[k].corners, d.corners)
            compared += 1
    assert roi.state.region_passes >= 8  # the regions were really used
    assert compared >= 20


def test_apriltag3_regions_match_full_frame_to_a_hundredth_of_a_pixel() -> None:
    """AprilTag 3 thresholds in tiles and fits quads on a decimated image: a crop (on a
    16 px grid) gives corners within ~0.007 px, not bit for bit. Its far tag (~20 px)
    comes and goes between frames: one it did not find last frame may wait for the next
    full pass, one it found is never lost."""
    pytest.importorskip("pupil_apriltags")
    world = _world(_two_markers("DICT_APRILTAG_36h11"))
    det = Detector("apriltag_36h11", backend="apriltag3")
    roi = RoiDetector(det, RoiConfig(full_every=1000))
    for img in _turning_frames(world, 10, w=0.4):
        tracked = set(roi.state.corners)
        got, want = _by_key(roi.detect(img)), _by_key(det.detect(img))
        assert tracked & set(want) <= set(got) and set(got) <= set(want)
        for k in got:
            np.testing.assert_allclose(got[k].corners, want[k].corners, atol=0.01)
    assert roi.state.region_passes >= 6


def test_a_marker_that_jumps_is_found_by_the_full_pass_in_the_same_frame() -> None:
    near = [MarkerSpec(3, 0.10, upright_pose(0.2, 0.3, 0.12, math.pi))]
    far = [MarkerSpec(3, 0.10, upright_pose(0.2, -0.3, 0.12, math.pi))]
    a, b = _turning_frames(_world(near), 3, w=0.0), _turning_frames(_world(far), 1, w=0.0)
    det = Detector("DICT_5X5_250")
    roi = RoiDetector(det, RoiConfig(full_every=1000))
    for img in a:
        assert [d.id for d in roi.detect(img)] == [3]
    assert not roi.state.last_full  # tracking in its region
    got = roi.detect(b[0])  # teleported to the other side of the image
    assert [d.id for d in got] == [3] and roi.state.last_full
    np.testing.assert_allclose(got[0].corners, det.detect(b[0])[0].corners, atol=0.01)


def test_a_new_marker_outside_the_regions_is_found_within_full_every_frames() -> None:
    one = [MarkerSpec(3, 0.10, upright_pose(0.2, 0.3, 0.12, math.pi))]
    two = [*one, MarkerSpec(7, 0.10, upright_pose(0.4, -0.35, 0.12, math.pi))]
    before, after = _turning_frames(_world(one), 3, 0.0), _turning_frames(_world(two), 10, 0.0)
    cfg = RoiConfig(full_every=5)
    roi = RoiDetector(Detector("DICT_5X5_250"), cfg)
    for img in before:
        roi.detect(img)
    late = next(k for k, img in enumerate(after) if 7 in {d.id for d in roi.detect(img)})
    assert late < cfg.full_every


def test_no_markers_means_a_full_pass_every_frame() -> None:
    frames = _turning_frames(_world([]), 4, 0.0)
    roi = RoiDetector(Detector("DICT_5X5_250"))
    for img in frames:
        assert roi.detect(img) == [] and roi.state.last_full
    assert roi.state.full_passes == 4 and roi.state.region_passes == 0


def test_disabled_or_period_one_never_uses_regions() -> None:
    frames = _turning_frames(_world(_two_markers()), 4, 0.0)
    for cfg in (RoiConfig(enabled=False), RoiConfig(full_every=1)):
        roi = RoiDetector(Detector("DICT_5X5_250"), cfg)
        for img in frames:
            roi.detect(img)
        assert roi.state.region_passes == 0


def test_overlapping_boxes_are_merged_and_a_size_change_reads_the_whole_frame() -> None:
    q = np.array([[100.0, 100], [140, 100], [140, 140], [100, 140]])
    st = RoiState(corners={("D", 1): q, ("D", 2): q + 30}, shape=(480, 640))
    boxes = plan_regions(st, RoiConfig(), (480, 640), 12)
    assert boxes is not None and len(boxes) == 1
    x0, y0, x1, y1 = boxes[0]
    assert x0 <= 100 - 12 and x1 >= 170 + 12 and y0 <= 100 - 12 and y1 >= 170 + 12
    assert plan_regions(st, RoiConfig(), (240, 320), 12) is None


def test_config_is_checked() -> None:
    for bad in ({"full_every": 0}, {"margin_rel": -1.0}, {"margin_px": -2}, {"max_area": 0.0},
                {"min_perimeter_rel": 1.0}, {"min_perimeter_rel": math.nan}):  # fmt: skip
        with pytest.raises(MarkerServoError):
            RoiConfig(**bad)


def test_a_box_reads_outlines_down_to_half_of_its_smallest_marker() -> None:
    big = np.array([[100.0, 100], [140, 100], [140, 140], [100, 140]])  # perimeter 160
    small = big / 4 + [118, 118]  # 10 px sides, inside the big one's box
    lone = big + 300
    st = RoiState(corners={("D", 1): big, ("D", 2): small, ("D", 3): lone}, shape=(480, 640))
    boxes = plan_regions(st, RoiConfig(), (480, 640), 12)
    assert boxes is not None and len(boxes) == 2
    floors = region_min_perimeters(st, boxes, 0.5)
    assert sorted(floors) == [20.0, 80.0]
    assert region_min_perimeters(RoiState(), boxes, 0.5) == [0.0, 0.0]
    with pytest.raises(MarkerServoError, match="one minimum perimeter per region"):
        Detector("DICT_5X5_250").detect_regions(np.zeros((480, 640), np.uint8), boxes,
                                                "gray", None, [20.0])  # fmt: skip


def test_a_close_markers_box_skips_its_cells_and_keeps_its_corners() -> None:
    """A marker 0.35 m ahead: its cells are outlines of their own; the box does not decode
    them (rejected candidates fall) and the marker's corners are the full frame's."""
    world = _world([MarkerSpec(3, 0.10, upright_pose(0.35, 0.0, 0.12, math.pi))], x=0.0)
    det = Detector("DICT_5X5_250")
    frames = _turning_frames(world, 6, w=0.2)
    roi = RoiDetector(det, RoiConfig(full_every=1000))
    for img in frames:
        got, want = roi.detect(img), det.detect(img)
        assert [d.id for d in got] == [d.id for d in want] == [3]
        np.testing.assert_array_equal(got[0].corners, want[0].corners)
    assert roi.state.region_passes == len(frames) - 1
    q = roi.state.corners[("DICT_5X5_250", 3)]
    regions = plan_regions(roi.state, roi.config, frames[-1].shape[:2], det.region_guard_px)
    assert regions is not None
    gray = np.ascontiguousarray(frames[-1].mean(axis=2).astype(np.uint8))
    x0, y0, x1, y1 = regions[0]
    crop = gray[y0:y1, x0:x1]
    every = det._cv_reader_for(crop, 640).read(crop)[1]
    floor = 0.5 * float(np.linalg.norm(q - np.roll(q, 1, axis=0), axis=1).sum())
    fewer = det._cv_reader_for(crop, 640, floor).read(crop)[1]
    assert len(fewer) < len(every) / 2
