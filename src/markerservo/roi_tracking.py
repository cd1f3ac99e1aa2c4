"""Detection on regions of interest: after a frame with markers, look only around them.

A servo loop sees the same few markers frame after frame, and most of a frame's detection
time goes to thresholding and tracing contours over pixels with no marker in them. So after
a frame with detections the next frames are read only in boxes around the last corners
(``Detector.detect_regions``: the same corners as the whole frame), grown by a margin
for the motion between frames and shifted by the marker's last motion, with a full-frame
pass

- every ``full_every`` frames (a marker that enters the view is found within that many),
- at once, in the same frame, when a marker read last frame is not found in its box or
  lies too near a box edge to be read exactly (a jump, a fast turn, a marker leaving),
- while the last frame had no markers, for a new image size, or when the boxes would cover
  most of the frame anyway.

A box reads only outlines at least half as long as the smallest marker it tracks (a marker
does not halve in a frame): the marker's own cells are then not decoded as candidates,
which was most of a box's cost. A smaller marker appearing in a box is found by the next
full-frame pass, as one appearing anywhere else.

This is a different thing from ``markerservo.roi`` (a second look at small rejected quads
within one frame). The state is a small dataclass; ``detect`` is synchronous and pure
given it, so the simulator, the ROS servo and tests drive it alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError
from markerservo.markers import ColorOrder, Detection, Detector, Region

FloatArray = NDArray[np.float64]
Key = tuple[str, int]  # (dictionary, id)

# Box corners snap to this grid: fewer distinct crop sizes (OpenCV readers are cached per
# size) and the same grid for every back end.
_ALIGN_PX = 16


@dataclass(frozen=True)
class RoiConfig:
    """When and where detection looks at part of a frame.

    ``full_every``: a full-frame pass at least every this many frames (1: every frame, the
    regions are then never used). ``margin_rel`` and ``margin_px``: a box is the marker's
    bounding box, also covering where its last motion would take it, grown by
    ``margin_rel`` x its longest side + ``margin_px`` on every side (the motion not
    predicted, plus the border the threshold window needs). ``max_area``: boxes covering
    more than this fraction of the frame are not worth it; the frame is read whole.
    ``min_perimeter_rel``: a box reads outlines of at least this fraction of the perimeter
    of the smallest marker it tracks (0: every outline the detector reads in a frame).
    """

    enabled: bool = True
    full_every: int = 8
    margin_rel: float = 0.2
    margin_px: int = 16
    max_area: float = 0.6
    min_perimeter_rel: float = 0.5

    def __post_init__(self) -> None:
        if not (isinstance(self.full_every, int) and self.full_every >= 1):
            raise MarkerServoError(f"full_every must be an integer >= 1, got {self.full_every!r}")
        if not (math.isfinite(self.margin_rel) and self.margin_rel >= 0):
            raise MarkerServoError(f"margin_rel must be a number >= 0, got {self.margin_rel!r}")
        if not (isinstance(self.margin_px, int) and self.margin_px >= 0):
            raise MarkerServoError(f"margin_px must be an integer >= 0, got {self.margin_px!r}")
        if not (math.isfinite(self.max_area) and 0 < self.max_area <= 1):
            raise MarkerServoError(f"max_area must be in (0, 1], got {self.max_area!r}")
        if not (math.isfinite(self.min_perimeter_rel) and 0 <= self.min_perimeter_rel < 1):
            raise MarkerServoError(
                f"min_perimeter_rel must be in [0, 1), got {self.min_perimeter_rel!r}"
            )


@dataclass
class RoiState:
    """What the last frame found: corners and per-frame motion of each marker."""

    corners: dict[Key, FloatArray] = field(default_factory=dict)
    motion: dict[Key, FloatArray] = field(default_factory=dict)  # px per frame (x, y)
    since_full: int = 0  # frames since the last full-frame pass
    shape: tuple[int, int] | None = None  # (height, width) of the last frame
    last_full: bool = True  # the last frame was read whole
    full_passes: int = 0
    region_passes: int = 0


def detect_roi(
    detector: Detector,
    state: RoiState,
    config: RoiConfig,
    image: NDArray[Any],
    color: ColorOrder = "bgr",
    camera: CameraModel | None = None,
) -> list[Detection]:
    """One frame's detections (as ``detector.detect`` gives them), reading only the
    regions of interest when that is safe; ``state`` is updated for the next frame."""
    shape = (int(np.shape(image)[0]), int(np.shape(image)[1])) if np.ndim(image) >= 2 else None
    regions = plan_regions(state, config, shape, detector.region_guard_px) if shape else None
    found: list[Detection] | None = None
    if regions is not None and shape is not None:
        floors = region_min_perimeters(state, regions, config.min_perimeter_rel)
        found = detector.detect_regions(image, regions, color, camera, floors)
        if not _complete(state, found, regions, shape, detector.region_guard_px):
            found = None
        else:
            state.region_passes += 1
    full = found is None
    if found is None:
        found = detector.detect(image, color, camera)
        state.full_passes += 1
    _update(state, found, shape, full)
    return found


def plan_regions(
    state: RoiState, config: RoiConfig, shape: tuple[int, int], guard_px: int
) -> list[Region] | None:
    """The boxes to read this frame, or None for a full-frame pass."""
    if (not config.enabled or not state.corners or shape != state.shape
            or state.since_full + 1 >= config.full_every):  # fmt: skip
        return None
    h, w = shape
    boxes: list[list[int]] = []
    for key, q in state.corners.items():
        pts = np.vstack([q, q + state.motion.get(key, np.zeros(2))])
        side = float(_sides(q).max())
        m = config.margin_rel * side + max(config.margin_px, guard_px)
        x0, y0 = pts.min(axis=0) - m
        x1, y1 = pts.max(axis=0) + m
        boxes.append([
            max(0, int(x0) // _ALIGN_PX * _ALIGN_PX), max(0, int(y0) // _ALIGN_PX * _ALIGN_PX),
            min(w, -(-math.ceil(x1) // _ALIGN_PX) * _ALIGN_PX),
            min(h, -(-math.ceil(y1) // _ALIGN_PX) * _ALIGN_PX),
        ])  # fmt: skip
    merged = _merge(boxes)
    area = sum((b[2] - b[0]) * (b[3] - b[1]) for b in merged)
    if area > config.max_area * h * w:
        return None
    return [(b[0], b[1], b[2], b[3]) for b in merged]


def region_min_perimeters(state: RoiState, regions: list[Region], rel: float) -> list[float]:
    """Per box, ``rel`` x the perimeter of the smallest marker of the last frame in it
    (0 for a box holding none)."""
    out = [math.inf] * len(regions)
    for q in state.corners.values():
        cx, cy = q.mean(axis=0).tolist()
        k = next((i for i, r in enumerate(regions) if r[0] <= cx < r[2] and r[1] <= cy < r[3]),
                 None)  # fmt: skip
        if k is not None:
            per = float(_sides(q).sum())
            out[k] = min(out[k], rel * per)
    return [0.0 if math.isinf(v) else v for v in out]


def _sides(q: FloatArray) -> FloatArray:
    """The four side lengths of a marker's corners (4, 2)."""
    return np.asarray(np.linalg.norm(q - np.roll(q, 1, axis=0), axis=1), dtype=np.float64)


def _merge(boxes: list[list[int]]) -> list[list[int]]:
    """Overlapping (or touching) boxes joined into their bounding box, until none overlap:
    a marker in the overlap of two crops would otherwise be read twice."""
    out = [list(b) for b in boxes]
    changed = True
    while changed:
        changed = False
        for i in range(len(out)):
            for j in range(i + 1, len(out)):
                a, b = out[i], out[j]
                if a[0] <= b[2] and b[0] <= a[2] and a[1] <= b[3] and b[1] <= a[3]:
                    out[i] = [min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])]
                    del out[j]
                    changed = True
                    break
            if changed:
                break
    return out


def _complete(
    state: RoiState, found: list[Detection], regions: list[Region], shape: tuple[int, int],
    guard_px: int,
) -> bool:  # fmt: skip
    """The regions' answer stands: every marker of the last frame was found again, each
    well inside its box (else its corners might differ from a full-frame pass)."""
    keys = {(d.dictionary, d.id) for d in found}
    if not set(state.corners) <= keys:
        return False
    h, w = shape
    for d in found:
        x0, y0 = d.corners.min(axis=0)
        x1, y1 = d.corners.max(axis=0)
        box = next((r for r in regions if r[0] <= x0 and x1 < r[2] and r[1] <= y0 and y1 < r[3]),
                   None)  # fmt: skip
        if box is None:
            return False
        # an edge of the box that is the image's own border needs no guard
        if ((box[0] > 0 and x0 - box[0] < guard_px) or (box[1] > 0 and y0 - box[1] < guard_px)
                or (box[2] < w and box[2] - x1 < guard_px)
                or (box[3] < h and box[3] - y1 < guard_px)):  # fmt: skip
            return False
    return True


def _update(
    state: RoiState, found: list[Detection], shape: tuple[int, int] | None, full: bool
) -> None:
    corners = {(d.dictionary, d.id): d.corners for d in found}
    motion = {}
    for key, q in corners.items():
        prev = state.corners.get(key)
        if prev is not None:
            motion[key] = q.mean(axis=0) - prev.mean(axis=0)
    state.corners, state.motion = corners, motion
    state.since_full = 0 if full else state.since_full + 1
    state.shape = shape
    state.last_full = full


@dataclass
class RoiDetector:
    """A ``Detector`` with the regions of interest: ``detect`` as the detector's, state
    kept between frames (``reset`` forgets it, e.g. when the camera changes)."""

    detector: Detector
    config: RoiConfig = field(default_factory=RoiConfig)
    state: RoiState = field(default_factory=RoiState)

    def detect(
        self, image: NDArray[Any], color: ColorOrder = "bgr", camera: CameraModel | None = None
    ) -> list[Detection]:
        return detect_roi(self.detector, self.state, self.config, image, color, camera)

    def reset(self) -> None:
        self.state = RoiState()
