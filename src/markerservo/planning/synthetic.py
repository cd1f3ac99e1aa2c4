"""A tiny ray caster for overhead test images: floor, red boxes, a disc robot, flat markers.

It exists so the mapping can be tested on images whose ground truth is exact, through any
``CameraModel`` (pinhole or fisheye): every pixel's ray (``undistort_points``) is cast
against the scene in the floor frame and the nearest hit gives the colour. Not a
simulator -- no lighting model, no time -- just geometry that is known to the millimetre.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.markers import DEFAULT_DICTIONARY, marker_image
from markerservo.planning.ground import GroundPlane
from markerservo.pose import rot_z, se3
from markerservo.robots import ROBOTS

FloatArray = NDArray[np.float64]
BGR = tuple[int, int, int]


@dataclass(frozen=True)
class Box:
    """An upright box: centre (x, y) on the floor, size (sx, sy), yaw, height (m)."""

    x: float
    y: float
    sx: float
    sy: float
    yaw: float = 0.0
    height: float = 0.2
    color: BGR = (40, 40, 200)


@dataclass(frozen=True)
class FlatMarker:
    """A marker lying flat (face up) at height ``z``; its x axis points along ``yaw``.

    ``size`` is the black square's edge; a white quiet zone of ``quiet_bits`` surrounds it.
    """

    marker_id: int
    x: float
    y: float
    yaw: float = 0.0
    size: float = 0.15
    z: float = 0.0
    dictionary: str = DEFAULT_DICTIONARY
    quiet_bits: int = 1

    @property
    def T_floor_marker(self) -> FloatArray:
        return se3(rot_z(self.yaw), [self.x, self.y, self.z])


@dataclass(frozen=True)
class Disc:
    """A cylinder standing on the floor (a robot body): centre, radius, height; by default
    the TurtleBot3 Burger's footprint radius and body height (``markerservo.robots``)."""

    x: float
    y: float
    radius: float = ROBOTS["turtlebot3_burger"].footprint.radius
    height: float = ROBOTS["turtlebot3_burger"].body.size[2]
    color: BGR = (70, 70, 70)


@dataclass(frozen=True)
class OverheadScene:
    boxes: Sequence[Box] = ()
    markers: Sequence[FlatMarker] = ()
    discs: Sequence[Disc] = ()
    floor_color: BGR = (150, 150, 150)
    floor_extent: tuple[float, float, float, float] | None = None  # outside: background
    background: BGR = (40, 40, 40)
    noise_sigma: float = 0.0
    seed: int = 0
    marker_height_above: float = field(default=0.001)  # markers sit on top of what is below


def _rays(camera: CameraModel, ground: GroundPlane) -> tuple[FloatArray, FloatArray]:
    """Camera centre (3,) and per-pixel ray directions (N, 3) in the floor frame."""
    w, h = camera.size
    vv, uu = np.mgrid[0:h, 0:w]
    px = np.column_stack([uu.ravel(), vv.ravel()]).astype(np.float64)
    xy = camera.undistort_points(px)
    d_cam = np.column_stack([xy, np.ones(xy.shape[0])])
    T = ground.T_floor_cam
    return np.asarray(T[:3, 3]), np.asarray(d_cam @ T[:3, :3].T)


def _plane_t(origin: FloatArray, dirs: FloatArray, z: float) -> FloatArray:
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (z - origin[2]) / dirs[:, 2]
    return np.where(t > 0, t, np.inf)


def _pixel_window(
    camera: CameraModel, ground: GroundPlane, xy: FloatArray, heights: Sequence[float]
) -> NDArray[np.int64]:
    """Flat indices of the pixels in the (padded) bounding box of floor points ``xy`` seen at
    ``heights``: the only pixels an object there can cover (lens bowing covered by the pad)."""
    w, h = camera.size
    px = np.vstack([ground.ground_to_pixel(xy, camera, z) for z in heights])
    px = px[np.all(np.isfinite(px), axis=1)]
    if len(px) == 0:
        return np.zeros(0, dtype=np.int64)
    lo, hi = px.min(axis=0), px.max(axis=0)
    pad = 0.15 * (hi - lo) + 4
    u0, v0 = np.maximum(np.floor(lo - pad), 0).astype(int)
    u1, v1 = np.minimum(np.ceil(hi + pad), [w - 1, h - 1]).astype(int)
    if u1 < u0 or v1 < v0:
        return np.zeros(0, dtype=np.int64)
    vv, uu = np.mgrid[v0 : v1 + 1, u0 : u1 + 1]
    return np.asarray((vv * w + uu).ravel(), dtype=np.int64)


def render_overhead(
    scene: OverheadScene, camera: CameraModel, ground: GroundPlane
) -> NDArray[np.uint8]:
    """The BGR image ``camera`` sees of ``scene`` (floor frame = ``ground``'s)."""
    w, h = camera.size
    o, d = _rays(camera, ground)
    n = d.shape[0]
    depth = np.full(n, np.inf)
    out = np.zeros((n, 3), dtype=np.float64)
    out[:] = scene.background

    def paint(
        idx: NDArray[np.int64], t: FloatArray, color: NDArray[Any] | BGR, hit: NDArray[np.bool_]
    ) -> None:
        sel = hit & (t < depth[idx])
        depth[idx[sel]] = t[sel]
        col = np.asarray(color, dtype=np.float64)
        out[idx[sel]] = col[sel] if col.ndim == 2 else col

    # Floor.
    everything = np.arange(n)
    t0 = _plane_t(o, d, 0.0)
    p0 = o + d * t0[:, None]
    on_floor = np.isfinite(t0)
    if scene.floor_extent is not None:
        x0, y0, x1, y1 = scene.floor_extent
        on_floor &= (p0[:, 0] >= x0) & (p0[:, 0] <= x1) & (p0[:, 1] >= y0) & (p0[:, 1] <= y1)
    paint(everything, t0, scene.floor_color, on_floor)

    # Boxes: slab test in each box's frame; the top face lighter than the sides.
    for box in scene.boxes:
        c, s = math.cos(box.yaw), math.sin(box.yaw)
        R = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # floor -> box frame
        hx, hy = box.sx / 2, box.sy / 2
        corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ R[:2, :2] + [
            box.x,
            box.y,
        ]
        idx = _pixel_window(camera, ground, corners, (0.0, box.height))
        ob = R @ (o - [box.x, box.y, 0.0])
        db = d[idx] @ R.T
        lo = np.array([-hx, -hy, 0.0])
        hi = np.array([hx, hy, box.height])
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (lo - ob) / db
            tb = (hi - ob) / db
        ta = np.where(np.isnan(ta), -np.inf, ta)
        tb = np.where(np.isnan(tb), np.inf, tb)
        tnear = np.minimum(ta, tb).max(axis=1)
        tfar = np.maximum(ta, tb).min(axis=1)
        hit = (tnear <= tfar) & (tfar > 0)
        top = np.abs(ob[2] + db[:, 2] * tnear - box.height) < 1e-6
        shade = np.where(top[:, None], 1.0, 0.75) * np.asarray(box.color, dtype=np.float64)
        paint(idx, np.maximum(tnear, 0.0), np.clip(shade, 0, 255), hit)

    # Discs (robot bodies): sampled heights of the cylinder.
    for disc in scene.discs:
        a = np.linspace(0, 2 * math.pi, 16, endpoint=False)
        ring = np.column_stack([disc.x + disc.radius * np.cos(a), disc.y + disc.radius * np.sin(a)])
        idx = _pixel_window(camera, ground, ring, (0.0, disc.height))
        for z in np.linspace(disc.height, 0.0, 4):
            t = _plane_t(o, d[idx], float(z))
            p = o + d[idx] * t[:, None]
            hit = np.isfinite(t) & (np.hypot(p[:, 0] - disc.x, p[:, 1] - disc.y) <= disc.radius)
            paint(idx, t, disc.color, hit)

    # Markers: texture lookup on their plane (bilinear, as a camera would blur it).
    for m in scene.markers:
        tex_core = marker_image(m.dictionary, m.marker_id, pixels_per_bit=16)
        bits = tex_core.shape[0] // 16  # marker bits + 2 border bits
        q = m.quiet_bits * 16
        tex = cv2.copyMakeBorder(tex_core, q, q, q, q, cv2.BORDER_CONSTANT, value=255)
        total = m.size * (bits + 2 * m.quiet_bits) / bits  # metres the texture spans
        half = total / 2
        z = m.z + scene.marker_height_above
        square = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
        c, s = math.cos(m.yaw), math.sin(m.yaw)
        idx = _pixel_window(camera, ground, square @ np.array([[c, s], [-s, c]]) + [m.x, m.y], (z,))
        t = _plane_t(o, d[idx], z)
        p = o + d[idx] * t[:, None]
        dx, dy = p[:, 0] - m.x, p[:, 1] - m.y
        u = c * dx + s * dy  # marker x (right)
        v = -s * dx + c * dy  # marker y (up)
        inside = np.isfinite(t) & (np.abs(u) <= half) & (np.abs(v) <= half)
        side = tex.shape[0]
        map_x = ((u + half) / total * side - 0.5).astype(np.float32).reshape(1, -1)
        map_y = ((half - v) / total * side - 0.5).astype(np.float32).reshape(1, -1)
        if map_x.size == 0:
            continue
        gray = cv2.remap(tex, map_x, map_y, cv2.INTER_LINEAR, borderValue=255)
        paint(idx, t, np.repeat(gray.reshape(-1, 1).astype(np.float64), 3, axis=1), inside)

    img = out.reshape(h, w, 3)
    if scene.noise_sigma > 0:
        rng = np.random.default_rng(scene.seed)
        img = img + rng.normal(0.0, scene.noise_sigma, img.shape).astype(np.float32)
    return np.asarray(np.clip(np.rint(img), 0, 255), dtype=np.uint8)


def downward_camera_pose(
    x: float = 0.0, y: float = 0.0, height: float = 2.5, yaw: float = 0.0, tilt: float = 0.0
) -> FloatArray:
    """T_world_cam of a camera at (x, y, height) looking straight down (image x along world
    x and image up along world y when yaw = 0), optionally tilted about its x axis."""
    R_down = np.diag([1.0, -1.0, -1.0])  # optical z = -world z, x = world x, y = -world y
    c, s = math.cos(tilt), math.sin(tilt)
    R_tilt = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return se3(rot_z(yaw) @ R_down @ R_tilt, [x, y, height])
