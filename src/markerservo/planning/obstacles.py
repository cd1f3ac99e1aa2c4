"""Obstacles by colour (seed 002 step 2: "detect red boxes applying a low/high mask").

The seed thresholds RGB; HSV is used here because red survives lighting changes better
there. Red straddles hue 0 (OpenCV hue is 0..180), so a threshold is a list of hue
ranges, and a range written ``lo > hi`` wraps through 180/0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.errors import MarkerServoError

Mask = NDArray[np.uint8]


@dataclass(frozen=True)
class HSVThresholds:
    """Hue ranges (OpenCV units, 0..180, inclusive) plus saturation and value bounds.

    The default is red: H in [0, 10] or [170, 180], S >= 100, V >= 60.
    """

    hue: tuple[tuple[int, int], ...] = ((0, 10), (170, 180))
    s_min: int = 100
    s_max: int = 255
    v_min: int = 60
    v_max: int = 255

    def __post_init__(self) -> None:
        if not self.hue:
            raise MarkerServoError("give at least one hue range")
        for lo, hi in self.hue:
            if not (0 <= lo <= 180 and 0 <= hi <= 180):
                raise MarkerServoError(
                    f"hue range {lo}-{hi} is outside 0..180 (OpenCV hue units, degrees/2)"
                )
        for name, lo, hi in (
            ("saturation", self.s_min, self.s_max),
            ("value", self.v_min, self.v_max),
        ):
            if not (0 <= lo <= hi <= 255):
                raise MarkerServoError(
                    f"{name} range {lo}-{hi} must satisfy 0 <= min <= max <= 255"
                )

    def hue_ranges(self) -> list[tuple[int, int]]:
        """Non-wrapping ranges: a wrapping ``lo > hi`` becomes [lo, 180] and [0, hi]."""
        out: list[tuple[int, int]] = []
        for lo, hi in self.hue:
            if lo <= hi:
                out.append((lo, hi))
            else:
                out.extend([(lo, 180), (0, hi)])
        return out

    @classmethod
    def parse(cls, spec: str) -> HSVThresholds:
        """'h=170-10,s=100-255,v=60-255' (any part may be left out; hue ranges joined by '+')."""
        base = cls()
        hue = base.hue
        s = (base.s_min, base.s_max)
        v = (base.v_min, base.v_max)
        try:
            for part in (p.strip() for p in spec.split(",") if p.strip()):
                key, val = (x.strip().lower() for x in part.split("=", 1))
                if key == "h":
                    hue = tuple(
                        (int(a), int(b)) for a, b in (r.split("-", 1) for r in val.split("+"))
                    )
                elif key in ("s", "v"):
                    lo, _, hi = val.partition("-")
                    rng = (int(lo), int(hi) if hi else 255)
                    if key == "s":
                        s = rng
                    else:
                        v = rng
                else:
                    raise ValueError(key)
        except ValueError as exc:
            raise MarkerServoError(
                f"cannot read HSV thresholds {spec!r}; write e.g. 'h=170-10,s=100-255,v=60-255'"
            ) from exc
        return cls(hue, s[0], s[1], v[0], v[1])


RED = HSVThresholds()


def hsv_mask(image_bgr: NDArray[Any], thresholds: HSVThresholds = RED) -> Mask:
    """255 where a BGR pixel falls inside the thresholds (no clean-up)."""
    img = np.asarray(image_bgr)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise MarkerServoError(
            f"obstacle detection needs an 8-bit BGR image, got dtype {img.dtype} shape {img.shape}"
        )
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    mask = np.zeros(img.shape[:2], dtype=np.uint8)
    t = thresholds
    for lo, hi in t.hue_ranges():
        part = cv2.inRange(hsv, (lo, t.s_min, t.v_min), (hi, t.s_max, t.v_max))
        mask = np.asarray(cv2.bitwise_or(mask, part), dtype=np.uint8)
    return np.asarray(mask, dtype=np.uint8)


def _ellipse(size: int) -> NDArray[np.uint8]:
    return np.asarray(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)), dtype=np.uint8)


def obstacle_mask(
    image_bgr: NDArray[Any],
    thresholds: HSVThresholds = RED,
    exclude_polygons: Sequence[NDArray[Any]] = (),
    open_px: int = 3,
    close_px: int = 7,
    min_area_px: int = 20,
) -> Mask:
    """Obstacle pixels (255) of an image: colour threshold, open (drop specks), close
    (fill holes), drop blobs smaller than ``min_area_px``, then blank ``exclude_polygons``
    (pixel polygons, e.g. marker quads and the robot footprint: never obstacles).
    """
    mask = hsv_mask(image_bgr, thresholds)
    if open_px > 1:
        mask = np.asarray(cv2.morphologyEx(mask, cv2.MORPH_OPEN, _ellipse(open_px)), np.uint8)
    if close_px > 1:
        mask = np.asarray(cv2.morphologyEx(mask, cv2.MORPH_CLOSE, _ellipse(close_px)), np.uint8)
    if min_area_px > 0:
        # Outer contours are much cheaper than connectedComponentsWithStats on a full frame.
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        small = [c for c in contours if cv2.contourArea(c) < min_area_px]
        if small:
            cv2.drawContours(mask, small, -1, 0, thickness=cv2.FILLED)
    polys = [
        np.round(np.asarray(p, dtype=np.float64)).astype(np.int32).reshape(-1, 1, 2)
        for p in exclude_polygons
        if np.all(np.isfinite(p)) and len(p) >= 3
    ]
    for poly in polys:  # one by one: fillPoly treats overlaps of a list as holes
        cv2.fillPoly(mask, [poly], 0)
    return np.asarray(mask, dtype=np.uint8)
