"""Fiducial dictionaries by the names people type, and the marker Detector.

Two back ends do the work: OpenCV's ArucoDetector (every ArUco and AprilTag family) and
AprilTag 3 (pupil-apriltags: tag36h11, tag25h9, tag16h5; ``markerservo.apriltag3``).
This module adds names, input checking, several dictionaries in one pass, the choice of
back end per dictionary (``resolve_backend``) and an id filter.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.apriltag3 import FAMILIES as APRILTAG3_FAMILIES
from markerservo.apriltag3 import AprilTagOptions, FamilyDetector
from markerservo.camera import CameraModel
from markerservo.corners import refine_corners_gradient
from markerservo.errors import DetectionError
from markerservo.roi import SmallMarkerPass, second_look

FloatArray = NDArray[np.float64]
Region = tuple[int, int, int, int]  # a pixel box (x0, y0, x1, y1), ends exclusive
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
    raise DetectionError(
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
        raise DetectionError(
            f"marker id {marker_id} is not in {canonical_dictionary_name(dictionary)} (ids 0..{n - 1})"
        )


def max_marker_ids() -> int:
    """The size of the largest dictionary: no marker id reaches it."""
    return max(dictionary_size(n) for n in DICTIONARIES)


def parse_ids(spec: str) -> list[int]:
    """'0-9,74' -> [0, 1, ..., 9, 74] (inclusive ranges, order kept, duplicates dropped).

    Ids beyond every dictionary (``max_marker_ids``) are refused before a range is built,
    so '0-999999999999' is an error, not gigabytes of ids."""
    ids: dict[int, None] = {}
    limit = max_marker_ids()
    try:
        for part in (p.strip() for p in spec.split(",")):
            if not part:
                continue
            if "-" in part[1:]:
                lo, hi = (int(v) for v in part.split("-", 1))
                if lo > hi:
                    raise ValueError(part)
            else:
                lo = hi = int(part)
            if hi >= limit:
                raise DetectionError(
                    f"marker ids {spec!r}: {hi} is beyond every dictionary (ids 0..{limit - 1})"
                )
            ids.update(dict.fromkeys(range(lo, hi + 1)))
    except ValueError as exc:
        raise DetectionError(
            f"cannot read marker ids {spec!r:.80}; write e.g. '7' or '0-9,74' (ranges inclusive)"
        ) from exc
    if not ids or min(ids) < 0:
        raise DetectionError(f"marker ids {spec!r}: give at least one id, none negative")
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


Backend = Literal["auto", "opencv", "apriltag3"]
ResolvedBackend = Literal["opencv", "apriltag3"]
BACKENDS: tuple[Backend, ...] = ("auto", "opencv", "apriltag3")

# The back end "auto" runs each dictionary on; a dictionary not listed runs on "opencv".
# measured in bench real: (placeholder, to be set from the real-photo measurements; until
# then every dictionary runs on OpenCV). Only APRILTAG3_FAMILIES may say "apriltag3".
AUTO_BACKEND: dict[str, ResolvedBackend] = {
    "DICT_APRILTAG_36h11": "opencv",
    "DICT_APRILTAG_25h9": "opencv",
    "DICT_APRILTAG_16h5": "opencv",
}


def check_backend(backend: str) -> Backend:
    """``backend`` if it is one of BACKENDS, else a DetectionError listing them."""
    for b in BACKENDS:
        if backend == b:
            return b
    raise DetectionError(
        f"unknown detection back end {backend!r}; valid values: {', '.join(BACKENDS)}"
    )


def resolve_backend(backend: str, dictionary: str) -> ResolvedBackend:
    """The back end that decodes ``dictionary``: "auto" picks per family the one that
    measured best on real photos (AUTO_BACKEND; measured in bench real: placeholder, OpenCV
    for every dictionary for now); "apriltag3" only for the families AprilTag 3 decodes."""
    b = check_backend(backend)
    name = canonical_dictionary_name(dictionary)
    if b == "auto":
        return AUTO_BACKEND.get(name, "opencv")
    if b == "apriltag3" and name not in APRILTAG3_FAMILIES:
        raise DetectionError(
            f"backend apriltag3 cannot decode {name} (it decodes "
            f"{', '.join(APRILTAG3_FAMILIES)}); use backend opencv or auto"
        )
    return b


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
    """OpenCV parameters tuned for servoing: sub-pixel corners (the start of the Detector's
    edge fit, which wants them within a fraction of a pixel), small and far markers."""
    p = cv2.aruco.DetectorParameters()
    p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    # Up to 80 % of the bits the dictionary can correct (OpenCV: 60 %). Far tags lose a bit
    # or two to blur and JPEG: on the hallway photos 0.6 finds 227 of 236, 0.8 finds 230;
    # no false id on 2,200 frames of real photos and blurred noise in any of the 5X5, 6X6,
    # ARUCO_ORIGINAL and 36h10/36h11 dictionaries (weak ones, 4X4_1000 and 16h5, give
    # false ids at either rate).
    p.errorCorrectionRate = 0.8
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
        # tests/test_pose_accuracy.py) and finds the same tags in the real photos.
        p.relativeCornerRefinmentWinSize = 0.5
    # Bits are read from the marker warped to this many pixels per cell. OpenCV's 4 aliases
    # small, blurred tags: with 6 the real AprilTag photos give 48/48 known tags (47 with 4);
    # 8 finds 230 of the 236 hallway sightings (229 with 6), no false ids.
    p.perspectiveRemovePixelPerCell = 8
    return p


def to_8bit(image: NDArray[np.uint16]) -> NDArray[np.uint8]:
    """Keep the top 8 bits the data actually uses: a 16-bit PNG (max 65535) shifts by 8,
    12-bit sensor data in uint16 (max 4095) by 4; a fixed >> 8 would leave it 0..15."""
    shift = max(0, int(image.max()).bit_length() - 8)
    return (image >> shift).astype(np.uint8)


def to_gray(image: NDArray[Any], color: ColorOrder = "bgr") -> NDArray[np.uint8]:
    """Any accepted image -> 8-bit gray, or a DetectionError saying what is wrong."""
    if not isinstance(image, np.ndarray):
        raise DetectionError(f"image must be a NumPy array, got {type(image).__name__}")
    if image.size == 0:
        raise DetectionError("image is empty")
    if image.dtype == np.uint16:
        image = to_8bit(image)
    elif image.dtype != np.uint8:
        raise DetectionError(f"image dtype must be uint8 or uint16, got {image.dtype}")
    if image.ndim == 2:
        return image
    if image.ndim != 3:
        raise DetectionError(f"image must be HxW or HxWxC, got shape {image.shape}")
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
        raise DetectionError(f"cannot read a {ch}-channel image as {color!r}")
    return np.asarray(cv2.cvtColor(image, code))


@dataclass
class Detector:
    """Find markers of one or more dictionaries in an image.

    >>> Detector("DICT_5X5_250").detect(image)            # doctest: +SKIP
    >>> Detector(["5X5_250", "apriltag_36h11"], ids=[0, 74])  # doctest: +SKIP
    >>> Detector("apriltag_36h11", backend="apriltag3")   # doctest: +SKIP

    ``backend``: "opencv" (ArucoDetector with ``parameters``), "apriltag3" (pupil-apriltags
    with ``apriltag`` options; AprilTag families only) or "auto" (per dictionary, see
    ``resolve_backend``); ``backends`` says which one each dictionary runs on. Corners mean
    the same either way (TL, TR, BR, BL, OpenCV's pixel centres).

    ``refine_edges`` (default) re-fits each marker's corners to the gradient maxima along
    its four edges (``markerservo.corners``), whichever back end found them: on rendered
    markers at 2 m the pose error falls from ~20 mm to ~1 mm, on the real hallway photos
    the median rotation inconsistency from 11 to ~4 degrees, for ~0.1 ms per marker.
    ``small_markers`` re-reads small quads OpenCV rejected in 2x upsampled crops
    (``markerservo.roi``; None turns it off): far tags of 15-40 px that it cannot read.
    """

    dictionaries: str | Sequence[str] = DEFAULT_DICTIONARY
    ids: Iterable[int] | None = None
    parameters: cv2.aruco.DetectorParameters | None = None
    refine_edges: bool = True
    small_markers: SmallMarkerPass | None = field(default_factory=SmallMarkerPass)
    backend: Backend = "auto"
    apriltag: AprilTagOptions | None = None
    names: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        dicts = (
            [self.dictionaries] if isinstance(self.dictionaries, str) else list(self.dictionaries)
        )
        if not dicts:
            raise DetectionError("give at least one marker dictionary")
        self.names = tuple(dict.fromkeys(canonical_dictionary_name(d) for d in dicts))
        if self.apriltag is not None and not isinstance(self.apriltag, AprilTagOptions):
            raise DetectionError(
                f"apriltag must be AprilTagOptions, got {type(self.apriltag).__name__}"
            )
        self._backends: dict[str, ResolvedBackend] = {
            n: resolve_backend(self.backend, n) for n in self.names
        }
        self._order = {n: k for k, n in enumerate(self.names)}
        self._allowed = None if self.ids is None else frozenset(int(i) for i in self.ids)
        params = self.parameters if self.parameters is not None else default_parameters()
        self._cv_names = tuple(n for n in self.names if self._backends[n] == "opencv")
        # OpenCV's sub-pixel step is run here, on the whole image, not inside detectMarkers:
        # on a 3x3 window (a small marker) cornerSubPix wanders by up to 3 px with the
        # last bits of the start point, so a crop (other coordinates) would give other
        # corners. Same call, same window, same image coordinates: the same corners.
        self._subpix = params.cornerRefinementMethod == cv2.aruco.CORNER_REFINE_SUBPIX
        self._refine_params = params
        if self._subpix:
            params = _copy_parameters(params)
            params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE
        self._cv = _OpenCVReader(self._cv_names, params) if self._cv_names else None
        self._params = params
        self._cv_regions: dict[tuple[int, int, int], _OpenCVReader] = {}  # sizes, level
        # A crop holds one candidate at ~45 % of its width: contours much smaller than that
        # are not worth decoding (OpenCV's rate is perimeter / the image's longer side).
        crop_params = _copy_parameters(self._refine_params)  # upsampled: OpenCV's own sub-pixel
        crop_params.minMarkerPerimeterRate = max(params.minMarkerPerimeterRate, 0.8)
        self._cv_crop = _OpenCVReader(self._cv_names, crop_params) if self._cv_names else None
        self._at3 = {
            n: FamilyDetector(n, self.apriltag)
            for n in self.names
            if self._backends[n] == "apriltag3"
        }
        border = int(params.markerBorderBits)
        self._modules = {
            n: marker_bits(n) + 2 * (border if self._backends[n] == "opencv" else 1)
            for n in self.names
        }

    @property
    def region_guard_px(self) -> int:
        """How far inside a box of ``detect_regions`` a marker's outline must lie to be found
        exactly as in the whole image: half the largest adaptive-threshold window (and of
        the sub-pixel corner window) plus a pixel."""
        p = self._params
        return max(int(p.adaptiveThreshWinSizeMax) // 2, int(p.cornerRefinementWinSize)) + 1

    @property
    def backends(self) -> dict[str, ResolvedBackend]:
        """The back end each dictionary runs on, in dictionary order."""
        return dict(self._backends)

    def detect(
        self, image: NDArray[Any], color: ColorOrder = "bgr", camera: CameraModel | None = None
    ) -> list[Detection]:
        """Detections sorted by (dictionary, id). ``color`` says how to read 3/4 channels;
        ``camera`` (its lens) lets the edge fit undistort the edges of a fisheye or strongly
        distorting lens, where they are curved in the image."""
        gray = to_gray(image, color)
        first, more = self._find(gray)
        return self._finish(gray, self._subpixel(gray, first) + more, camera)

    def detect_regions(
        self,
        image: NDArray[Any],
        regions: Sequence[Region],
        color: ColorOrder = "bgr",
        camera: CameraModel | None = None,
        min_perimeter_px: Sequence[float] | None = None,
    ) -> list[Detection]:
        """``detect`` on the pixel boxes ``regions`` ((x0, y0, x1, y1), ends exclusive,
        inside the image, not overlapping) only, corners in full-image pixels.

        A marker whose outline lies at least ``region_guard_px`` inside its box (or on the
        image's own border) gets exactly the corners ``detect`` gives it: OpenCV reads each
        box with the whole image's perimeter limits, the adaptive threshold differs only
        within half its window of a box's edge, and the edge fit runs on the full image.
        Only the boxes are converted to gray (a colour frame's remaining pixels are never
        read). ``min_perimeter_px``: per box, outlines shorter than this are not read
        there (never below the detector's own limit): a box around a marker need not
        decode that marker's cells as candidates."""
        if min_perimeter_px is not None and len(min_perimeter_px) != len(regions):
            raise DetectionError(
                f"give one minimum perimeter per region: {len(min_perimeter_px)} for "
                f"{len(regions)} regions"
            )
        gray = _gray_of_regions(image, color, regions)
        full_dim = max(gray.shape[:2])
        first: list[tuple[str, int, FloatArray]] = []
        more: list[tuple[str, int, FloatArray]] = []
        for k, (x0, y0, x1, y1) in enumerate(regions):
            crop = gray[y0:y1, x0:x1]
            if crop.shape[0] < 8 or crop.shape[1] < 8:
                continue
            shift = np.array([x0, y0], dtype=np.float64)
            shortest = 0.0 if min_perimeter_px is None else float(min_perimeter_px[k])
            a, b = self._find(crop, full_dim, shortest)
            first += [(n, i, q + shift) for n, i, q in a]
            more += [(n, i, q + shift) for n, i, q in b]
        return self._finish(gray, self._subpixel(gray, first) + more, camera)

    def _find(
        self, gray: NDArray[np.uint8], full_dim: int | None = None, min_perimeter_px: float = 0.0
    ) -> tuple[list[tuple[str, int, FloatArray]], list[tuple[str, int, FloatArray]]]:
        """(dictionary, id, corners) of every back end on ``gray``: OpenCV's first pass
        (before its sub-pixel step, ``_subpixel``) and the rest; ``full_dim``: the longer
        side of the image ``gray`` is a crop of (None: ``gray`` is the image), and
        ``min_perimeter_px`` the shortest outline OpenCV reads in it."""
        first: list[tuple[str, int, FloatArray]] = []
        found: list[tuple[str, int, FloatArray]] = []
        if self._cv is not None and self._cv_crop is not None:
            reader = (self._cv if full_dim is None
                      else self._cv_reader_for(gray, full_dim, min_perimeter_px))  # fmt: skip
            first, rejected = reader.read(gray)
            if self.small_markers is not None and rejected:
                modules = max(self._modules[n] for n in self._cv_names)
                crop_reader = self._cv_crop
                found += second_look(
                    gray, lambda crop: crop_reader.read(crop)[0], [q for *_, q in first],
                    rejected, modules, self.small_markers,
                )  # fmt: skip
        for name, at3 in self._at3.items():
            found += [(name, i, q) for i, q in at3.detect(gray)]
        return first, found

    def _subpixel(
        self, gray: NDArray[np.uint8], found: list[tuple[str, int, FloatArray]]
    ) -> list[tuple[str, int, FloatArray]]:
        """OpenCV's CORNER_REFINE_SUBPIX as detectMarkers runs it (its window: the
        relative window x the mean module size, capped), on the whole image."""
        if not self._subpix or not found:
            return found
        p = self._refine_params
        rel = float(getattr(p, "relativeCornerRefinmentWinSize", 0.0))
        crit = (cv2.TERM_CRITERIA_MAX_ITER | cv2.TERM_CRITERIA_EPS,
                int(p.cornerRefinementMaxIterations), float(p.cornerRefinementMinAccuracy))  # fmt: skip
        out = []
        for name, marker_id, q in found:
            pts = np.ascontiguousarray(q, dtype=np.float32).reshape(4, 1, 2)
            win = int(p.cornerRefinementWinSize)
            if rel > 0:  # OpenCV >= 4.9: float32 mean side / modules, rounded half-even
                side = np.float32(0)
                for k in range(4):
                    side += np.float32(np.sqrt(np.sum((pts[k, 0] - pts[(k + 1) % 4, 0]) ** 2)))
                module = side / np.float32(4 * (marker_bits(name) + 2 * int(p.markerBorderBits)))
                win = min(win, max(1, int(np.rint(np.float32(rel) * module))))
            cv2.cornerSubPix(gray, pts, (win, win), (-1, -1), crit)
            out.append((name, marker_id, pts.reshape(4, 2).astype(np.float64)))
        return out

    def _cv_reader_for(
        self, crop: NDArray[np.uint8], full_dim: int, min_perimeter_px: float = 0.0
    ) -> _OpenCVReader:
        """A reader for a crop of an image whose longer side is ``full_dim``: OpenCV's
        perimeter limits are rates of the image's longer side, so they are rescaled to
        keep the whole image's limits in pixels (a crop must not accept smaller quads),
        the lower one raised to ``min_perimeter_px`` (rounded down to a quarter octave:
        a few readers serve every size)."""
        level = 0  # the raised limit in quarter octaves (0: the whole image's own)
        if min_perimeter_px > self._params.minMarkerPerimeterRate * full_dim:
            level = math.floor(4.0 * math.log2(min_perimeter_px))
        key = (full_dim, max(crop.shape[:2]), level)
        reader = self._cv_regions.get(key)
        if reader is None:
            if len(self._cv_regions) > 256:  # crop sizes vary: bound the cache
                self._cv_regions.clear()
            p = _copy_parameters(self._params)
            scale = full_dim / key[1]
            p.minMarkerPerimeterRate = self._params.minMarkerPerimeterRate * scale
            if level:
                p.minMarkerPerimeterRate = max(p.minMarkerPerimeterRate, 2.0 ** (level / 4.0) / key[1])
            p.maxMarkerPerimeterRate = self._params.maxMarkerPerimeterRate * scale
            reader = self._cv_regions[key] = _OpenCVReader(self._cv_names, p)
        return reader

    def _finish(
        self, gray: NDArray[np.uint8], found: list[tuple[str, int, FloatArray]],
        camera: CameraModel | None,
    ) -> list[Detection]:  # fmt: skip
        out: list[Detection] = []
        for name, marker_id, corners in found:
            self._append(out, marker_id, name, corners)
        out.sort(key=lambda d: (self._order[d.dictionary], d.id))
        if self.refine_edges and out:
            refined = refine_corners_gradient(
                gray, np.stack([d.corners for d in out]), camera=camera
            )
            out = [Detection(d.id, d.dictionary, q) for d, q in zip(out, refined, strict=True)]
        return out

    def _append(
        self, out: list[Detection], marker_id: int, name: str, corners: NDArray[Any]
    ) -> None:
        if self._allowed is not None and marker_id not in self._allowed:
            return
        out.append(Detection(marker_id, name, np.asarray(corners, dtype=np.float64).reshape(4, 2)))


def _gray_of_regions(
    image: NDArray[Any], color: ColorOrder, regions: Sequence[Region]
) -> NDArray[np.uint8]:
    """8-bit gray of the image's size, correct inside ``regions``: a gray frame as it is, a
    colour one converted box by box (its other pixels are left unset, never read)."""
    if not (isinstance(image, np.ndarray) and image.dtype == np.uint8 and image.ndim == 3
            and image.shape[2] in (3, 4) and image.size):  # fmt: skip
        return to_gray(image, color)
    gray = np.empty(image.shape[:2], dtype=np.uint8)
    for x0, y0, x1, y1 in regions:
        if x1 > x0 and y1 > y0:
            gray[y0:y1, x0:x1] = to_gray(image[y0:y1, x0:x1], color)
    return gray


def _copy_parameters(p: cv2.aruco.DetectorParameters) -> cv2.aruco.DetectorParameters:
    q = cv2.aruco.DetectorParameters()
    for name in dir(p):
        if not name.startswith("_") and not callable(getattr(p, name)):
            setattr(q, name, getattr(p, name))
    return q


class _OpenCVReader:
    """OpenCV's ArucoDetector for one or more dictionaries (one pass where OpenCV >= 4.10
    has detectMarkersMultiDict, else one pass per dictionary)."""

    def __init__(self, names: Sequence[str], params: cv2.aruco.DetectorParameters) -> None:
        self.names = tuple(names)
        self._one = cv2.aruco.ArucoDetector(get_dictionary(self.names[0]), params)
        self._multi = len(self.names) > 1 and hasattr(self._one, "detectMarkersMultiDict")
        if self._multi:
            self._one.setDictionaries([get_dictionary(n) for n in self.names])
        self._singles = [cv2.aruco.ArucoDetector(get_dictionary(n), params) for n in self.names]

    def read(
        self, gray: NDArray[np.uint8]
    ) -> tuple[list[tuple[str, int, FloatArray]], list[NDArray[Any]]]:
        """The markers found (dictionary, id, corners) and the rejected candidates."""
        out: list[tuple[str, int, FloatArray]] = []
        rejected: list[NDArray[Any]] = []
        if self._multi:
            corners, ids, rej, dict_idx = self._one.detectMarkersMultiDict(gray)
            rejected += list(rej)
            if ids is not None:
                for c, i, k in zip(corners, ids.ravel(), np.asarray(dict_idx).ravel(), strict=True):
                    out.append((self.names[int(k)], int(i), np.asarray(c, np.float64).reshape(4, 2)))
            return out, rejected
        for name, det in zip(self.names, self._singles, strict=True):
            corners, ids, rej = det.detectMarkers(gray)
            rejected += list(rej)
            if ids is not None:
                for c, i in zip(corners, ids.ravel(), strict=True):
                    out.append((name, int(i), np.asarray(c, np.float64).reshape(4, 2)))
        return out, rejected
