"""Sub-pixel marker corners from the four edges of the black square.

OpenCV's corner refinements look at the corner itself (SUBPIX: a gradient saddle in a small
window; CONTOUR: the thresholded contour), where lens blur, motion blur and JPEG round the
black square: on the real hallway photos the corners of a 20-40 px tag move by up to a pixel
and the poses of static tags disagree by a median 11 degrees. Straight edges are better
evidence than corners: AprilTag 3 fits a line to each edge (``refine_edges`` in its C code)
and its rotations are three times more consistent. OpenCV offers no such refinement
(CORNER_REFINE_APRILTAG re-runs the whole AprilTag quad search, ~25x slower here), so it is
written here, vectorised over the four edges.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel

FloatArray = NDArray[np.float64]

_STEP_PX = 0.25  # sampling step across an edge


def refine_corners_gradient(
    gray: NDArray[Any],
    corners: NDArray[Any],
    search_px: float = 2.0,
    half_gradient_px: float = 0.5,
    step_px: float = _STEP_PX,
    camera: CameraModel | None = None,
) -> FloatArray:
    """Corners as intersections of lines fitted to the edges' gradient maxima.

    Along each edge, points sampled over its whole length are moved across it to the
    gradient-weighted mean position within ``search_px``: the weight is the squared
    dark-to-bright difference over ``2 * half_gradient_px`` pointing outwards (gradients of
    the other sign, from the white cells inside the border, are ignored), which is where
    the blurred edge is steepest whatever the blur. A total-least-squares line is fitted per
    edge and adjacent lines are intersected (AprilTag 3's method on OpenCV's candidates).

    ``corners``: one marker (4, 2) or a frame's markers (M, 4, 2), TL, TR, BR, BL (clockwise
    in the image, y down); all markers of a frame in one call cost about as much as one
    (the work is a single remap). A marker keeps its corners when an edge is shorter than
    4 px, has no usable gradient, two edges are parallel, or a corner would move further
    than ``3 * search_px``.

    """
    lens = camera if camera is not None and camera.distorted else None
    return _refine(gray, corners, search_px, half_gradient_px, step_px, lens)


_NEXT = np.array([1, 2, 3, 0])  # edge e runs from corner e to corner e + 1
_PREV = np.array([3, 0, 1, 2])


@cache
def _grid(
    n_along: int, search_px: float, step_px: float, half: float
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float64]]:
    """Sample positions along an edge (fractions), across it (px, outer and inner rows of
    the difference) and the offsets themselves."""
    alpha = (np.arange(1, n_along + 1) / (n_along + 1.0)).astype(np.float32)
    offs = np.arange(-search_px, search_px + 1e-9, step_px)
    across = (offs[None, :] + np.array([half, -half])[:, None]).astype(np.float32)
    return alpha, across, offs


def _refine(
    gray: NDArray[Any], corners: NDArray[Any], search_px: float, half_gradient_px: float,
    step_px: float, lens: CameraModel | None,
) -> FloatArray:  # fmt: skip
    c = np.asarray(corners, dtype=np.float64)
    single = c.ndim == 2
    c = c.reshape(-1, 4, 2)
    m = c.shape[0]
    if m == 0:
        return c.copy()
    good: NDArray[np.bool_] = np.asarray(np.isfinite(c).all(axis=(1, 2)))
    c0 = np.where(good[:, None, None], c, 0.0)
    edge = c0[:, _NEXT] - c0  # (M, 4, 2)
    length = np.sqrt((edge * edge).sum(axis=2))
    good &= length.min(axis=1) >= 4.0
    length[~good] = 1.0
    normal = edge[..., ::-1] * np.array([1.0, -1.0]) / length[..., None]  # outward (y down)
    n_along = int(min(max(float(length.max()) / 4.0, 16), 32))
    alpha, across, offs = _grid(n_along, search_px, step_px, half_gradient_px)
    # samples (M, 4, outer/inner, n, offsets) at c + alpha edge + (offset +- h) normal, per
    # coordinate in float32 (the maps remap wants; this is the hot part of the function)
    c32, e32, n32 = c0.astype(np.float32), edge.astype(np.float32), normal.astype(np.float32)
    maps = [
        (
            (c32[:, :, xy, None] + e32[:, :, xy, None] * alpha)[:, :, None, :, None]
            + n32[:, :, xy, None, None, None] * across[:, None, :]
        ).reshape(-1, offs.size)
        for xy in (0, 1)
    ]
    vals = cv2.remap(gray, maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    vals = vals.reshape(m, 4, 2, n_along, offs.size).astype(np.float32)
    diff = np.maximum(vals[:, :, 0] - vals[:, :, 1], 0.0)  # bright outside minus dark inside
    weight = (diff * diff).astype(np.float64)
    total = weight.sum(axis=-1)  # (M, 4, n)
    ok = total > 0
    good &= ok.sum(axis=2).min(axis=1) >= 3
    pos = (weight @ offs) / np.where(ok, total, 1.0)
    base = c0[:, :, None, :] + alpha[:, None].astype(np.float64) * edge[:, :, None, :]
    pts_e = base + pos[..., None] * normal[:, :, None, :]  # edge points (M, 4, n, 2)
    if lens is not None:  # straight lines live in the undistorted image: fit them there
        pts_e = lens.undistort_points(pts_e.reshape(-1, 2)).reshape(pts_e.shape)
    # total-least-squares line per edge: centroid and principal direction of its points
    w = ok.astype(np.float64)[..., None]
    mean = (pts_e * w).sum(axis=2) / np.maximum(w.sum(axis=2), 1.0)  # (M, 4, 2)
    d = (pts_e - mean[:, :, None, :]) * w
    sxx, syy = (d * d).sum(axis=2).transpose(2, 0, 1)
    sxy = (d[..., 0] * d[..., 1]).sum(axis=2)
    theta = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    vec = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    # corner e joins edge e-1 (into it) and edge e (out of it): pa + s va = mean_e + u vec_e
    pa, va = mean[:, _PREV], vec[:, _PREV]
    den = va[..., 1] * vec[..., 0] - va[..., 0] * vec[..., 1]
    good &= np.abs(den).min(axis=1) >= 1e-6
    r = mean - pa
    s = (r[..., 1] * vec[..., 0] - r[..., 0] * vec[..., 1]) / np.where(good[:, None], den, 1.0)
    out = pa + s[..., None] * va
    if lens is not None:
        out = lens.distort_normalized(np.where(good[:, None, None], out, 0.0).reshape(-1, 2))
        out = out.reshape(m, 4, 2)
    moved = np.sqrt(((out - c0) ** 2).sum(axis=2)).max(axis=1)
    good &= moved <= 3.0 * search_px  # (NaN compares False)
    out = np.where(good[:, None, None], out, c)
    return out[0] if single else out
