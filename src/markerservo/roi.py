"""Second look at small markers: re-read OpenCV's rejected candidates at twice the size.

A far tag of 12-40 px has cells of 1.5-5 px; after JPEG and blur OpenCV finds its square but
cannot read the bits and rejects it. Reading the whole frame upsampled finds them but costs
2.4x a frame (measured on the hallway photos). Only small, square-ish rejected quads with
texture inside that no detection covers are worth a second look, so each is cropped with a
margin, upsampled and detected again; on the hallway photos that is a crop every few frames.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
# A first-pass reader: image -> (dictionary, id, corners) per marker found.
Reader = Callable[[NDArray[np.uint8]], list[tuple[str, int, FloatArray]]]


@dataclass(frozen=True)
class SmallMarkerPass:
    """Which rejected candidates get a second look, and how.

    ``max_cell_px``: a candidate whose cells (side / modules) are larger was read well enough
    the first time. Each crop is upsampled so its cells become ``target_cell_px`` (by 2x at
    least, ``max_scale`` at most): on rendered 12 px tags 3-4x reads twice as many as 2x.
    ``margin``: crop margin as a fraction of the candidate's side (the quiet zone and some
    wall around it, for thresholding).
    ``max_crops``: a bound on the extra work per frame (a cluttered image has many small
    rejected quads). ``min_inner_std``: the grey-level spread inside the black border below
    which a quad is a plain dark square (a chessboard field, a switch plate), not a marker:
    on the hallway photos the rejected quads that were tags had 27-55, the others a median
    of 1.5 and a 90th percentile of 10.
    """

    max_cell_px: float = 5.0
    target_cell_px: float = 6.0
    max_scale: float = 4.0
    margin: float = 0.4
    max_crops: int = 8
    min_inner_std: float = 12.0


def _side(quad: FloatArray) -> tuple[float, float]:
    s = np.linalg.norm(quad - np.roll(quad, 1, axis=0), axis=1)
    return float(s.min()), float(s.max())


def _inner_std(gray: NDArray[np.uint8], quad: FloatArray, modules: int) -> float:
    """Grey-level standard deviation of the quad's cells inside its one-cell border."""
    cell = 3
    n = modules * cell
    dst = np.array([[0, 0], [n, 0], [n, n], [0, n]], dtype=np.float32)
    H = cv2.getPerspectiveTransform(quad.astype(np.float32), dst)
    warped = cv2.warpPerspective(gray, H, (n, n), flags=cv2.INTER_LINEAR)
    _mean, std = cv2.meanStdDev(warped[cell:-cell, cell:-cell])
    return float(std[0, 0])


def second_look(
    gray: NDArray[np.uint8],
    read: Reader,
    found: Sequence[FloatArray],
    rejected: Sequence[NDArray[Any]],
    modules: int,
    config: SmallMarkerPass,
) -> list[tuple[str, int, FloatArray]]:
    """(dictionary, id, corners in full-image pixels) of markers read in upsampled crops.

    ``found`` are the corners already detected (their neighbourhood is skipped);
    ``modules`` the number of cells across the black square (bits + 2 border cells).
    """
    h, w = gray.shape[:2]
    if not rejected:
        return []
    quads = np.asarray(rejected, dtype=np.float64).reshape(-1, 4, 2)
    sides = np.linalg.norm(quads - np.roll(quads, 1, axis=1), axis=2)
    lo, hi = sides.min(axis=1), sides.max(axis=1)
    # small and square-ish (a frame has 50-200 rejected quads: filtered in one go)
    keep = (hi <= config.max_cell_px * modules) & (lo >= 4.0) & (lo >= 0.4 * hi)
    ctrs = quads.mean(axis=1)
    if found and keep.any():
        f = np.asarray(found, dtype=np.float64).reshape(-1, 4, 2)
        f_size = np.linalg.norm(f - np.roll(f, 1, axis=1), axis=2).max(axis=1)
        dist = np.linalg.norm(ctrs[:, None, :] - f.mean(axis=1)[None, :, :], axis=2)
        keep &= ~np.any(dist < f_size[None, :], axis=1)  # not a part of a marker found
    looked: list[tuple[FloatArray, float]] = []
    out: list[tuple[str, int, FloatArray]] = []
    for k in np.flatnonzero(keep):
        if len(looked) >= config.max_crops:
            break
        quad, ctr = quads[k], ctrs[k]
        if any(np.linalg.norm(ctr - c) < 0.5 * s for c, s in looked):
            continue
        if _inner_std(gray, quad, modules) < config.min_inner_std:
            continue
        looked.append((ctr, float(hi[k])))
        cell = float(hi[k]) / modules
        scale = min(max(config.target_cell_px / cell, 2.0), config.max_scale)
        half = float(hi[k]) * (0.5 + config.margin) + 4.0
        x0, y0 = int(max(0.0, ctr[0] - half)), int(max(0.0, ctr[1] - half))
        x1, y1 = int(min(w, ctr[0] + half + 1)), int(min(h, ctr[1] + half + 1))
        if x1 - x0 < 8 or y1 - y0 < 8:
            continue
        crop = np.asarray(
            cv2.resize(gray[y0:y1, x0:x1], None, fx=scale, fy=scale,
                       interpolation=cv2.INTER_CUBIC),
            dtype=np.uint8,
        )  # fmt: skip
        for name, marker_id, q in read(crop):
            # pixel centres: crop pixel u is image pixel x0 + (u + 0.5) / scale - 0.5
            full = (np.asarray(q, dtype=np.float64).reshape(4, 2) + 0.5) / scale - 0.5
            full += (x0, y0)
            c = full.mean(axis=0)
            if any(np.linalg.norm(c - o.mean(axis=0)) < 0.5 * _side(o)[1] for *_, o in out):
                continue
            out.append((name, marker_id, full))
    return out
