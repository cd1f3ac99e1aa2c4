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


def _refine(
    gray: NDArray[Any], corners: NDArray[Any], search_px: float, half_gradient_px: float,
    step_px: float, lens: CameraModel | None,
) -> FloatArray:  # fmt: skip
    c = np.asarray(corners, dtype=np.float64)
    single = c.ndim == 2
    c = c.reshape(-1, 4, 2)
    if c.shape[0] == 0:
        return c.copy()
    edge = np.roll(c, -1, axis=1) - c  # (M, 4, 2)
    length = np.hypot(edge[..., 0], edge[..., 1])
    good = np.all(np.isfinite(c), axis=(1, 2)) & (np.nan_to_num(length).min(axis=1) >= 4.0)
    length = np.where(good[:, None], length, 1.0)
    normal = np.stack([edge[..., 1], -edge[..., 0]], axis=-1) / length[..., None]  # outward
    n_along = int(min(max(np.nanmax(length) / 4.0, 16), 32))
    alpha = np.arange(1, n_along + 1, dtype=np.float64) / (n_along + 1.0)
    base = c[:, :, None, :] + alpha[None, None, :, None] * edge[:, :, None, :]  # (M, 4, n, 2)
    offs = np.arange(-search_px, search_px + 1e-9, step_px)
    # samples (M, 4, outer/inner, n, offsets) at base + (offset +- h) * normal, built per
    # coordinate in float32 (the maps remap wants; this is the hot part of the function)
    side = np.array([half_gradient_px, -half_gradient_px])
    across = (offs[None, :] + side[:, None]).astype(np.float32)  # (2, k)
    base32 = np.where(good[:, None, None, None], base, 0.0).astype(np.float32)
    normal32 = normal.astype(np.float32)
    maps = [
        (
            base32[:, :, None, :, None, xy]
            + across[None, None, :, None, :] * normal32[:, :, None, None, None, xy]
        ).reshape(-1, offs.size)
        for xy in (0, 1)
    ]
    vals = cv2.remap(gray, maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    vals = vals.astype(np.float32)
    vals = vals.reshape(c.shape[0], 4, 2, n_along, offs.size)
    diff = vals[:, :, 0] - vals[:, :, 1]  # bright outside minus dark inside
    weight = np.square(np.maximum(diff, 0.0), dtype=np.float64)
    total = weight.sum(axis=-1)  # (M, 4, n)
    ok = total > 0
    good &= ok.sum(axis=2).min(axis=1) >= 3
    pos = (weight @ offs) / np.where(ok, total, 1.0)
    pts_e = base + pos[..., None] * normal[:, :, None, :]  # edge points (M, 4, n, 2)
    if lens is not None:  # straight lines live in the undistorted image: fit them there
        pts_e = lens.undistort_points(pts_e.reshape(-1, 2)).reshape(pts_e.shape)
    # total-least-squares line per edge: centroid and principal direction of its points
    w = ok.astype(np.float64)
    cnt = np.maximum(w.sum(axis=2), 1.0)
    mean = (pts_e * w[..., None]).sum(axis=2) / cnt[..., None]  # (M, 4, 2)
    d = (pts_e - mean[:, :, None, :]) * w[..., None]
    sxx = (d[..., 0] ** 2).sum(axis=2)
    syy = (d[..., 1] ** 2).sum(axis=2)
    sxy = (d[..., 0] * d[..., 1]).sum(axis=2)
    theta = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    vec = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    # corner e joins edge e-1 (into it) and edge e (out of it): pa + s va = mean_e + u vec_e
    pa, va = np.roll(mean, 1, axis=1), np.roll(vec, 1, axis=1)
    den = va[..., 0] * -vec[..., 1] + vec[..., 0] * va[..., 1]
    good &= np.abs(den).min(axis=1) >= 1e-6
    r = mean - pa
    s = (r[..., 0] * -vec[..., 1] + vec[..., 0] * r[..., 1]) / np.where(good[:, None], den, 1.0)
    out = pa + s[..., None] * va
    if lens is not None:
        out = lens.distort_normalized(np.nan_to_num(out).reshape(-1, 2)).reshape(out.shape)
    moved = np.hypot(*(np.nan_to_num(out - c, nan=np.inf)).transpose(2, 0, 1)).max(axis=1)
    good &= moved <= 3.0 * search_px
    out = np.where(good[:, None, None], out, c)
    return out[0] if single else out
