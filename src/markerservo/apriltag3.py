"""AprilTag 3 (pupil-apriltags) as a back end of ``markers.Detector``.

Why a module of its own, and not a plain ``pupil_apriltags.Detector``:

- **Destruction order.** pupil-apriltags 1.0.4 frees the tag families *before* the
  detector in ``Detector.__del__``; the C library then touches the freed families and the
  process aborts at random, typically when a second detector is collected
  (pupil-labs/apriltags PR #65, still open). ``SafeDetector`` frees them in the order
  AprilTag's own example does: the detector first, then the families.
- **Corner order.** AprilTag returns ``p[0..3]`` counter-clockwise from the bottom-left of
  the tag *as AprilTag draws it*; OpenCV draws (and decodes) its DICT_APRILTAG_* markers
  turned by half a turn, so in OpenCV's terms ``p`` is TR, TL, BL, BR. AprilTag also puts
  pixel centres at +0.5 (OpenCV: at integers). ``to_opencv_corners`` converts both, so a
  ``Detection`` means the same whichever back end found it.
- **decode_sharpening.** pupil-apriltags stores ``int(decode_sharpening)`` into a C double
  (0.25 becomes 0: no sharpening); ``family_detector`` writes the value as given.

pupil-apriltags is imported on first use, so importing ``markerservo.markers`` stays cheap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from markerservo.errors import MarkerServoError

# OpenCV dictionary name -> AprilTag family. pupil-apriltags also has tagCircle*,
# tagStandard* and tagCustom48h12, which OpenCV has no dictionary for; OpenCV's 36h10 is
# not in pupil-apriltags.
FAMILIES: dict[str, str] = {
    "DICT_APRILTAG_16h5": "tag16h5",
    "DICT_APRILTAG_25h9": "tag25h9",
    "DICT_APRILTAG_36h11": "tag36h11",
}

MAX_HAMMING = 2  # pupil-apriltags registers every family with 2 correctable bits


@dataclass(frozen=True)
class AprilTagOptions:
    """The AprilTag 3 detector settings a user may want (pupil-apriltags' defaults).

    ``quad_decimate``: find quads on an image this many times smaller (faster, a little
    less recall on small tags; decoding is at full resolution). ``quad_sigma``: Gaussian
    blur (px) before finding quads, e.g. 0.8 for noisy images (< 0 sharpens).
    ``refine_edges``: snap quad edges to strong gradients (worth it with decimation).
    ``decode_sharpening``: sharpening of the decoded bits (helps small tags).
    ``max_hamming``: drop detections that needed more corrected bits than this (0..2).
    """

    quad_decimate: float = 2.0
    quad_sigma: float = 0.0
    nthreads: int = 1
    refine_edges: bool = True
    decode_sharpening: float = 0.25
    max_hamming: int = MAX_HAMMING

    def __post_init__(self) -> None:
        if not (math.isfinite(self.quad_decimate) and self.quad_decimate >= 1.0):
            raise MarkerServoError(f"quad_decimate must be >= 1, got {self.quad_decimate}")
        if not math.isfinite(self.quad_sigma):
            raise MarkerServoError(f"quad_sigma must be a finite number, got {self.quad_sigma}")
        if isinstance(self.nthreads, bool) or not isinstance(self.nthreads, int):
            raise MarkerServoError(f"nthreads must be an integer, got {self.nthreads!r}")
        if self.nthreads < 1:
            raise MarkerServoError(f"nthreads must be >= 1, got {self.nthreads}")
        if not (math.isfinite(self.decode_sharpening) and self.decode_sharpening >= 0.0):
            raise MarkerServoError(f"decode_sharpening must be >= 0, got {self.decode_sharpening}")
        if isinstance(self.max_hamming, bool) or self.max_hamming not in range(MAX_HAMMING + 1):
            raise MarkerServoError(
                f"max_hamming must be 0, 1 or 2 (AprilTag 3 corrects at most {MAX_HAMMING} "
                f"bits), got {self.max_hamming!r}"
            )


@cache
def safe_detector_class() -> type[Any]:
    """``pupil_apriltags.Detector`` with a destructor that frees the detector first.

    A MarkerServoError when pupil-apriltags is not installed.
    """
    try:
        import pupil_apriltags
    except ImportError as exc:  # a core dependency, but a broken install says so clearly
        raise MarkerServoError(
            "the apriltag3 back end needs pupil-apriltags (pip install pupil-apriltags); "
            "or use backend opencv"
        ) from exc

    class SafeDetector(pupil_apriltags.Detector):
        def __del__(self) -> None:
            ptr = getattr(self, "tag_detector_ptr", None)
            if ptr is None:
                return
            self.tag_detector_ptr = None
            self.libc.apriltag_detector_destroy.restype = None
            self.libc.apriltag_detector_destroy(ptr)
            families: dict[str, Any] = dict(self.tag_families)
            self.tag_families.clear()
            for family, tf in families.items():
                destroy = getattr(self.libc, f"{family}_destroy", None)
                if destroy is not None:
                    destroy.restype = None
                    destroy(tf)

    return SafeDetector


def family_detector(family: str, options: AprilTagOptions | None = None) -> Any:
    """A safely destroyed pupil-apriltags detector of one family, set up from ``options``."""
    o = options or AprilTagOptions()
    det = safe_detector_class()(
        families=family,
        nthreads=o.nthreads,
        quad_decimate=o.quad_decimate,
        quad_sigma=o.quad_sigma,
        refine_edges=int(o.refine_edges),
        decode_sharpening=o.decode_sharpening,
    )
    det.tag_detector_ptr.contents.decode_sharpening = float(o.decode_sharpening)
    return det


def to_opencv_corners(p: NDArray[Any]) -> NDArray[np.float64]:
    """AprilTag's corners (TR, TL, BL, BR in OpenCV's terms, pixel centres at +0.5) ->
    OpenCV's TL, TR, BR, BL with pixel centres at integers."""
    c = np.asarray(p, dtype=np.float64).reshape(4, 2)
    return np.asarray(c[[1, 0, 3, 2]] - 0.5)


class FamilyDetector:
    """One AprilTag family on AprilTag 3: gray image -> (id, OpenCV-order corners)."""

    def __init__(self, dictionary: str, options: AprilTagOptions | None = None) -> None:
        if dictionary not in FAMILIES:
            raise MarkerServoError(
                f"AprilTag 3 cannot decode {dictionary}; it decodes "
                f"{', '.join(FAMILIES)}: use backend opencv or auto"
            )
        self.options = options or AprilTagOptions()
        self._det = family_detector(FAMILIES[dictionary], self.options)

    def detect(self, gray: NDArray[np.uint8]) -> list[tuple[int, NDArray[np.float64]]]:
        """Detections of a uint8 gray image, as (id, corners TL TR BR BL)."""
        img = np.ascontiguousarray(gray, dtype=np.uint8)
        return [
            (int(t.tag_id), to_opencv_corners(t.corners))
            for t in self._det.detect(img)
            if int(t.hamming) <= self.options.max_hamming
        ]
