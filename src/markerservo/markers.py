"""Fiducial dictionaries by the names people type, and the marker Detector.

OpenCV's ArucoDetector does the work (it decodes ArUco and AprilTag families alike);
this module adds names, input checking, several dictionaries in one pass and an id filter.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.errors import MarkerServoError

ColorOrder = Literal["bgr", "rgb", "gray", "bgra", "rgba"]

DEFAULT_DICTIONARY = "DICT_5X5_250"  # seed 000


def _canonical_table() -> dict[str, int]:
    """Every OpenCV predefined dictionary, keyed by its canonical OpenCV name."""
    table: dict[str, int] = {}
    for attr in dir(cv2.aruco):
        if not attr.startswith("DICT_"):
            continue
        name = attr
        if attr.startswith("DICT_APRILTAG_") or attr.startswith("DICT_ARUCO_MIP_"):
            # OpenCV exposes both DICT_APRILTAG_36h11 and DICT_APRILTAG_36H11; keep the
            # lower-case family spelling that the AprilTag project uses.
            prefix, fam = attr.rsplit("_", 1)
            name = f"{prefix}_{fam.lower()}"
        table[name] = int(getattr(cv2.aruco, attr))
    return table


DICTIONARIES: dict[str, int] = _canonical_table()
DICTIONARY_NAMES: tuple[str, ...] = tuple(sorted(DICTIONARIES))


def _key(name: str) -> str:
    return name.strip().upper().replace("-", "_").removeprefix("DICT_")


_LOOKUP: dict[str, str] = {_key(n): n for n in DICTIONARIES}


def canonical_dictionary_name(name: str) -> str:
    """'5X5_250', 'dict_5x5_250', 'apriltag_36h11', 'tag36h11' -> the OpenCV name."""
    key = _key(name)
    if key.startswith("TAG") and key[3:5].isdigit():  # AprilTag's own 'tag36h11'
        key = "APRILTAG_" + key[3:]
    if key in _LOOKUP:
        return _LOOKUP[key]
    raise MarkerServoError(
        f"unknown marker dictionary {name!r}; valid names: {', '.join(DICTIONARY_NAMES)}"
    )


@cache
def get_dictionary(name: str) -> cv2.aruco.Dictionary:
    """The OpenCV Dictionary object for any accepted spelling of its name."""
    return cv2.aruco.getPredefinedDictionary(DICTIONARIES[canonical_dictionary_name(name)])


def dictionary_size(name: str) -> int:
    return int(get_dictionary(name).bytesList.shape[0])


def marker_bits(name: str) -> int:
    return int(get_dictionary(name).markerSize)


def check_marker_id(dictionary: str, marker_id: int) -> None:
    n = dictionary_size(dictionary)
    if not 0 <= marker_id < n:
        raise MarkerServoError(
            f"marker id {marker_id} is not in {canonical_dictionary_name(dictionary)} (ids 0..{n - 1})"
        )


def parse_ids(spec: str) -> list[int]:
    """'0-9,74' -> [0, 1, ..., 9, 74] (inclusive ranges, order kept, duplicates dropped)."""
    ids: dict[int, None] = {}
    try:
        for part in (p.strip() for p in spec.split(",")):
            if not part:
                continue
            if "-" in part[1:]:
                lo, hi = (int(v) for v in part.split("-", 1))
                if lo > hi:
                    raise ValueError(part)
                ids.update(dict.fromkeys(range(lo, hi + 1)))
            else:
                ids[int(part)] = None
    except ValueError as exc:
        raise MarkerServoError(
            f"cannot read marker ids {spec!r}; write e.g. '7' or '0-9,74' (ranges inclusive)"
        ) from exc
    if not ids or min(ids) < 0:
        raise MarkerServoError(f"marker ids {spec!r}: give at least one id, none negative")
    return list(ids)


def marker_image(
    dictionary: str, marker_id: int, pixels_per_bit: int = 1, border_bits: int = 1
) -> NDArray[np.uint8]:
    """The marker bitmap (black border included, no quiet zone), uint8 0/255.

    Side = (bits + 2*border_bits) * pixels_per_bit pixels.
    """
    check_marker_id(dictionary, marker_id)
    d = get_dictionary(dictionary)
    side = (d.markerSize + 2 * border_bits) * pixels_per_bit
    img = cv2.aruco.generateImageMarker(d, marker_id, side, borderBits=border_bits)
    return np.asarray(img, dtype=np.uint8)


@dataclass(frozen=True, eq=False)
class Detection:
    """One detected marker: corners in pixels, OpenCV order TL, TR, BR, BL."""

    id: int
    dictionary: str
    corners: NDArray[np.float64]

    @property
    def center(self) -> NDArray[np.float64]:
        """Intersection of the diagonals (the projected centre, exact under perspective)."""
        p0, p1, p2, p3 = self.corners
        d1, d2 = p2 - p0, p3 - p1
        den = d1[0] * d2[1] - d1[1] * d2[0]
        if abs(den) < 1e-12:
            return np.asarray(self.corners.mean(axis=0))
        s = ((p1[0] - p0[0]) * d2[1] - (p1[1] - p0[1]) * d2[0]) / den
        return np.asarray(p0 + s * d1)

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "dictionary": self.dictionary,
            "corners": self.corners.round(3).tolist(),
            "center": self.center.round(3).tolist(),
        }


def default_parameters() -> cv2.aruco.DetectorParameters:
    """OpenCV parameters tuned for servoing: sub-pixel corners, small and far markers."""
    p = cv2.aruco.DetectorParameters()
    p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    p.cornerRefinementWinSize = 5
    p.cornerRefinementMaxIterations = 30
    p.cornerRefinementMinAccuracy = 0.01
    # OpenCV drops a candidate within 3 px of the border. When a close marker's white quiet
    # zone is cut by the image edge (a robot 0.3 m from a marker that drifts sideways), that
    # rule loses a marker whose black square is fully in view; ID decoding still guards.
    p.minDistanceToBorder = 0
    # Two adaptive-threshold scales (3 and 23 px windows) instead of OpenCV's three
    # (3, 13, 23): the middle one found no marker the other two missed on the real photos
    # (48/48 either way) or in the closed-loop tests, and dropping it saves ~30% per frame.
    p.adaptiveThreshWinSizeStep = 20
    if hasattr(p, "relativeCornerRefinmentWinSize"):  # OpenCV >= 4.9 (sic, OpenCV's spelling)
        # The sub-pixel window is capped at this fraction of a module. OpenCV's 0.3 leaves
        # a 3x3 window on a far marker and the corners drift ~0.7 px inward (blur rounds
        # the corner); 0.5 halves that on rendered markers at 2 m (see
        # tests/test_detect_pose_accuracy.py) and finds the same tags in the real photos.
        p.relativeCornerRefinmentWinSize = 0.5
    # Bits are read from the marker warped to this many pixels per cell. OpenCV's 4 aliases
    # small, blurred tags: with 6 the real AprilTag photos give 48/48 known tags (47 with 4),
    # no false ids, for ~4 % more time.
    p.perspectiveRemovePixelPerCell = 6
    return p


def to_8bit(image: NDArray[np.uint16]) -> NDArray[np.uint8]:
    """Keep the top 8 bits the data actually uses: a 16-bit PNG (max 65535) shifts by 8,
    12-bit sensor data in uint16 (max 4095) by 4; a fixed >> 8 would leave it 0..15."""
    shift = max(0, int(image.max()).bit_length() - 8)
    return (image >> shift).astype(np.uint8)


def to_gray(image: NDArray[Any], color: ColorOrder = "bgr") -> NDArray[np.uint8]:
    """Any accepted image -> 8-bit gray, or a MarkerServoError saying what is wrong."""
    if not isinstance(image, np.ndarray):
        raise MarkerServoError(f"image must be a NumPy array, got {type(image).__name__}")
    if image.size == 0:
        raise MarkerServoError("image is empty")
    if image.dtype == np.uint16:
        image = to_8bit(image)
    elif image.dtype != np.uint8:
        raise MarkerServoError(f"image dtype must be uint8 or uint16, got {image.dtype}")
    if image.ndim == 2:
        return image
    if image.ndim != 3:
        raise MarkerServoError(f"image must be HxW or HxWxC, got shape {image.shape}")
    ch = image.shape[2]
    if ch == 1:
        return np.ascontiguousarray(image[:, :, 0])
    codes = {
        ("bgr", 3): cv2.COLOR_BGR2GRAY,
        ("rgb", 3): cv2.COLOR_RGB2GRAY,
        ("bgra", 4): cv2.COLOR_BGRA2GRAY,
        ("rgba", 4): cv2.COLOR_RGBA2GRAY,
        ("bgr", 4): cv2.COLOR_BGRA2GRAY,
        ("rgb", 4): cv2.COLOR_RGBA2GRAY,
    }
    code = codes.get((color, ch))
    if code is None:
        raise MarkerServoError(f"cannot read a {ch}-channel image as {color!r}")
    return np.asarray(cv2.cvtColor(image, code))


_EDGE_STEP_PX = 0.25  # profile sampling step across an edge


def refine_corners_by_edges(
    gray: NDArray[np.uint8], corners: NDArray[Any], modules: int
) -> NDArray[np.float64]:
    """Corners as intersections of the four black-square edges fitted to sub-pixel edge points.

    Why: cornerSubPix (OpenCV's SUBPIX refinement) looks at the corner itself, where lens
    blur rounds the black square; its corners sit 0.2-0.7 px inside the true ones and the
    pose comes out too far (about 1 % at 2 m for a 25 px marker). Straight edge segments
    away from the corners are unaffected by that rounding: along each edge (middle 70 %)
    the intensity profile across the edge is sampled, the crossing of the level halfway
    between the black border and the white quiet zone is the edge point (unbiased for any
    symmetric blur), a robust line is fitted per edge and adjacent lines are intersected.

    ``corners`` TL, TR, BR, BL (clockwise in the image); ``modules`` = bits + 2 border
    modules across the black square. Falls back to the given corners whenever an edge has
    too little contrast or the result moves a corner further than half a module.
    """
    c = np.asarray(corners, dtype=np.float64).reshape(4, 2)
    nxt = np.roll(c, -1, axis=0)
    length = np.linalg.norm(nxt - c, axis=1)
    if not np.all(np.isfinite(c)) or np.any(length < 4.0):
        return c
    module = float(length.mean()) / modules
    half = float(np.clip(0.5 * module, 1.0, 5.0))  # stay inside the 1-module black border
    offs = np.arange(-half, half + 1e-9, _EDGE_STEP_PX)
    n_along = int(np.clip(length.max() / 1.5, 6, 48))
    t = np.linspace(0.15, 0.85, n_along)
    d = (nxt - c) / length[:, None]
    normal = np.stack([d[:, 1], -d[:, 0]], axis=1)  # outward for clockwise corners (y down)
    base = c[:, None, :] + t[None, :, None] * (nxt - c)[:, None, :]  # (4, n, 2)
    pts = base[:, :, None, :] + offs[None, None, :, None] * normal[:, None, None, :]
    k = offs.size
    map_x = pts[..., 0].reshape(4 * n_along, k).astype(np.float32)
    map_y = pts[..., 1].reshape(4 * n_along, k).astype(np.float32)
    prof = cv2.remap(gray, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    prof = prof.astype(np.float64)
    q = max(1, k // 4)
    dark, bright = prof[:, :q].mean(axis=1), prof[:, -q:].mean(axis=1)
    level = 0.5 * (dark + bright)
    above = prof >= level[:, None]
    rising = ~above[:, :-1] & above[:, 1:]
    dist = np.where(rising, np.abs(offs[:-1])[None, :], np.inf)  # crossing nearest the guess
    j = np.argmin(dist, axis=1)
    rows = np.arange(4 * n_along)
    p0, p1 = prof[rows, j], prof[rows, j + 1]
    ok = np.isfinite(dist[rows, j]) & (bright - dark > 10.0) & (p1 > p0)
    frac = (level - p0) / np.where(p1 > p0, p1 - p0, 1.0)
    edge_pts = base.reshape(-1, 2) + (offs[j] + frac * _EDGE_STEP_PX)[:, None] * np.repeat(
        normal, n_along, axis=0
    )
    lines = []
    for e in range(4):
        sel = ok[e * n_along : (e + 1) * n_along]
        if int(sel.sum()) < 3:
            return c
        pts_e = edge_pts[e * n_along : (e + 1) * n_along][sel].astype(np.float32)
        vx, vy, x0, y0 = cv2.fitLine(pts_e, cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
        lines.append((np.array([x0, y0], dtype=np.float64), np.array([vx, vy], dtype=np.float64)))
    out = np.empty((4, 2))
    for e in range(4):  # corner e joins edge e-1 (into it) and edge e (out of it)
        (pa, va), (pb, vb) = lines[e - 1], lines[e]
        den = va[0] * -vb[1] + vb[0] * va[1]
        if abs(den) < 1e-6:
            return c
        r = pb - pa
        sa = (r[0] * -vb[1] + vb[0] * r[1]) / den
        out[e] = pa + sa * va
    if np.max(np.linalg.norm(out - c, axis=1)) > max(1.5, 0.5 * module):
        return c
    return out


@dataclass
class Detector:
    """Find markers of one or more dictionaries in an image.

    >>> Detector("DICT_5X5_250").detect(image)            # doctest: +SKIP
    >>> Detector(["5X5_250", "apriltag_36h11"], ids=[0, 74])  # doctest: +SKIP

    ``refine_edges=True`` re-fits each marker's corners to its edges
    (``refine_corners_by_edges``): corner bias 0.2-0.3 px -> < 0.1 px, 2 m pose error
    ~20 mm -> ~2 mm on rendered markers, for roughly 0.3 ms per marker.
    """

    dictionaries: str | Sequence[str] = DEFAULT_DICTIONARY
    ids: Iterable[int] | None = None
    parameters: cv2.aruco.DetectorParameters | None = None
    refine_edges: bool = False
    names: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        dicts = (
            [self.dictionaries] if isinstance(self.dictionaries, str) else list(self.dictionaries)
        )
        if not dicts:
            raise MarkerServoError("give at least one marker dictionary")
        self.names = tuple(dict.fromkeys(canonical_dictionary_name(d) for d in dicts))
        self._allowed = None if self.ids is None else frozenset(int(i) for i in self.ids)
        params = self.parameters if self.parameters is not None else default_parameters()
        self._detector = cv2.aruco.ArucoDetector(get_dictionary(self.names[0]), params)
        self._multi = len(self.names) > 1 and hasattr(self._detector, "detectMarkersMultiDict")
        if self._multi:
            self._detector.setDictionaries([get_dictionary(n) for n in self.names])
        self._singles = [cv2.aruco.ArucoDetector(get_dictionary(n), params) for n in self.names]
        border = int(params.markerBorderBits)
        self._modules = {n: marker_bits(n) + 2 * border for n in self.names}

    def detect(self, image: NDArray[Any], color: ColorOrder = "bgr") -> list[Detection]:
        """Detections sorted by (dictionary, id). ``color`` says how to read 3/4 channels."""
        gray = to_gray(image, color)
        out: list[Detection] = []
        if self._multi:
            corners, ids, _rej, dict_idx = self._detector.detectMarkersMultiDict(gray)
            if ids is not None:
                for c, i, k in zip(corners, ids.ravel(), np.asarray(dict_idx).ravel(), strict=True):
                    self._append(out, int(i), self.names[int(k)], c)
        else:
            for name, det in zip(self.names, self._singles, strict=True):
                corners, ids, _rej = det.detectMarkers(gray)
                if ids is not None:
                    for c, i in zip(corners, ids.ravel(), strict=True):
                        self._append(out, int(i), name, c)
        out.sort(key=lambda d: (self.names.index(d.dictionary), d.id))
        if self.refine_edges:
            out = [
                Detection(
                    d.id,
                    d.dictionary,
                    refine_corners_by_edges(gray, d.corners, self._modules[d.dictionary]),
                )
                for d in out
            ]
        return out

    def _append(
        self, out: list[Detection], marker_id: int, name: str, corners: NDArray[Any]
    ) -> None:
        if self._allowed is not None and marker_id not in self._allowed:
            return
        out.append(Detection(marker_id, name, np.asarray(corners, dtype=np.float64).reshape(4, 2)))
