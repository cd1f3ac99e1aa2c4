"""Image synthesis for the simulator: exact planar projection of flat-shaded polygons and
textures (the approach of ViSP's ``vpImageSimulator``), then lens distortion.

A plane with texture coordinates (u, v) maps to the ideal image by the homography
H = K [r1 r2 t] A (seed 000 eq. (1) restricted to Z = 0 of the plane frame), which
``cv2.warpPerspective`` evaluates exactly per pixel. Occlusion is the painter's
algorithm (far to near) over convex solids whose back faces are culled. Polygons are
clipped against the near plane and the view frustum before projection, so nothing
behind the camera is drawn and nothing wraps around the image border.

Lenses with distortion are rendered through an ideal pinhole image that is resampled
by a cached ``cv2.remap`` whose map is the exact inverse of the camera model
(``CameraModel.undistort_points``), so the distorted image and
``CameraModel.project`` agree.

Pixel convention: OpenCV's — integer coordinates are pixel centres, pixel (0, 0) covers
[-0.5, 0.5]^2; the same holds for texture pixels.

Cost (issue 16): the per-frame Python around the OpenCV calls is kept small. Items whose
bounding sphere lies outside the view are skipped before any per-face work (no pixel
changes: such an item draws nothing); a solid's faces, and a room's floor and walls
(``Mesh``), are culled and projected in one NumPy product, and only faces across the
frustum are clipped one by one; robot bodies are built once and ``Placed``; a fixed
camera reuses its drawing of the static layers. ``gray=True`` draws one channel (flat
colours as ``cvtColor`` grays them, gray textures), the gray of the BGR image to within
a level at a third of the memory traffic: what detection needs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cache, lru_cache
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError
from markerservo.markers import get_dictionary, marker_bits

Mat = NDArray[np.float64]
Image = NDArray[np.uint8]
BGR = tuple[int, int, int]

NEAR_M = 0.005  # near clipping plane (m)
_SHIFT = 4  # fixed-point bits for sub-pixel polygon vertices
_SCALE = float(1 << _SHIFT)
MAX_RAY_ANGLE = math.radians(72.0)  # wide lenses: rays beyond this show the background


# --- textures -----------------------------------------------------------------------
@cache
def marker_texture(
    dictionary: str, marker_id: int, quiet_cells: float = 1.0, px_per_cell: int = 8
) -> Image:
    """BGR bitmap of a marker with its white quiet zone, ``px_per_cell`` pixels per bit.

    The black square spans bits + 2 cells; the quiet zone adds ``quiet_cells`` (rounded to
    whole texture pixels) on each side.
    """
    out = cv2.cvtColor(marker_texture_gray(dictionary, marker_id, quiet_cells, px_per_cell),
                       cv2.COLOR_GRAY2BGR)  # fmt: skip
    out.setflags(write=False)
    return np.asarray(out, dtype=np.uint8)


@cache
def marker_texture_gray(
    dictionary: str, marker_id: int, quiet_cells: float = 1.0, px_per_cell: int = 8
) -> Image:
    """``marker_texture`` as one gray channel (black and white: the same values)."""
    d = get_dictionary(dictionary)
    side = (d.markerSize + 2) * px_per_cell
    img = cv2.aruco.generateImageMarker(d, marker_id, side, borderBits=1)
    q = round(quiet_cells * px_per_cell)
    out = np.asarray(cv2.copyMakeBorder(img, q, q, q, q, cv2.BORDER_CONSTANT, value=255))
    out.setflags(write=False)
    return np.asarray(out, dtype=np.uint8)


@dataclass(frozen=True, eq=False)
class MarkerDecal:
    """A fiducial marker: ``size`` is the black square's edge (m), as in ``MarkerSizes``.

    ``T_world_marker``: OpenCV's marker frame (origin at the centre, x right, y up, z out of
    the printed face).
    """

    marker_id: int
    dictionary: str
    size: float
    T_world_marker: Mat
    quiet_cells: float = 1.0
    backing: BGR | None = (225, 225, 225)  # colour of the back side; None: invisible

    _cells: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_cells", marker_bits(self.dictionary) + 2)

    @property
    def cells(self) -> int:
        return self._cells

    @property
    def extent(self) -> float:
        """Edge of the printed square including the quiet zone (m)."""
        return self.size * (self.cells + 2 * self.quiet_cells) / self.cells

    def texture_for(self, px_per_m: float, gray: bool = False) -> Image:
        """The mip level whose texture pixels are no larger than the image pixels."""
        cell_px = px_per_m * self.size / self.cells
        ppc = 1
        while ppc < cell_px and ppc < 64:
            ppc *= 2
        make = marker_texture_gray if gray else marker_texture
        return make(self.dictionary, self.marker_id, self.quiet_cells, ppc)


@dataclass(frozen=True, eq=False)
class TextureDecal:
    """Any BGR texture on a plane (chessboard, poster): ``width_m`` x ``height_m``, centred."""

    texture: Image
    width_m: float
    height_m: float
    T_world_plane: Mat
    backing: BGR | None = None
    _gray: list[Image] = field(default_factory=list, init=False, repr=False)

    def texture_for(self, px_per_m: float, gray: bool = False) -> Image:
        if not gray:
            return self.texture
        if not self._gray:  # converted once, on first use
            tex = self.texture
            self._gray.append(tex if tex.ndim == 2 else _to_gray(tex))
        return self._gray[0]

    @property
    def extent(self) -> float:
        return max(self.width_m, self.height_m)


Decal = MarkerDecal | TextureDecal


def _decal_frame(d: Decal) -> tuple[Mat, float, float]:
    if isinstance(d, MarkerDecal):
        e = d.extent
        return d.T_world_marker, e, e
    return d.T_world_plane, d.width_m, d.height_m


def _decal_radius(d: Decal) -> float:
    _, w, h = _decal_frame(d)
    return 0.5 * math.hypot(w, h)


# --- geometry -----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Polygon:
    """A flat-coloured planar convex polygon (Nx3 world points, counter-clockwise seen from
    the side its ``normal`` points to). ``normal`` None: visible from both sides."""

    points: Mat
    color: BGR
    normal: Mat | None = None


@dataclass(frozen=True, eq=False)
class Solid:
    """A convex body: faces (back faces culled) and the decals stuck on them."""

    name: str
    faces: Sequence[Polygon]
    decals: Sequence[Decal] = ()
    center: Mat = field(default_factory=lambda: np.zeros(3))
    _normals: Mat = field(init=False, repr=False)
    _offsets: Mat = field(init=False, repr=False)
    # the faces stacked (F x V x 3), each padded to the most vertices by repeating its
    # last one (fillConvexPoly fills the same pixels): projected in one product
    _verts: Mat = field(init=False, repr=False)
    _radius: float = field(init=False, repr=False)
    _inks: dict[bool, list[Ink]] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        # Face planes n.p = d, for culling every face in one product (no normal: always).
        if all(f.normal is not None for f in self.faces):
            n = np.array([f.normal for f in self.faces], dtype=np.float64).reshape(-1, 3)
            p0 = np.array([f.points[0] for f in self.faces], dtype=np.float64).reshape(-1, 3)
            d = np.einsum("ij,ij->i", n, p0)
        else:
            n = np.array(
                [f.normal if f.normal is not None else (0.0, 0.0, 0.0) for f in self.faces]
            )
            d = np.array([float(f.normal @ f.points[0]) if f.normal is not None else -np.inf
                          for f in self.faces])  # fmt: skip
        object.__setattr__(self, "_normals", n.reshape(-1, 3))
        object.__setattr__(self, "_offsets", d)
        verts = _padded([f.points for f in self.faces])
        object.__setattr__(self, "_verts", verts)
        ctr = np.asarray(self.center, np.float64)
        r = float(np.sqrt(np.max(np.sum((verts - ctr) ** 2, axis=2)))) if len(verts) else 0.0
        for dc in self.decals:
            r = max(r, float(np.linalg.norm(_decal_frame(dc)[0][:3, 3] - ctr)) + _decal_radius(dc))
        object.__setattr__(self, "_radius", r)

    @property
    def radius(self) -> float:
        """Bounding sphere about ``center`` holding every face and decal."""
        return self._radius

    def facing(self, cam_world: Mat) -> list[int]:
        """Indices of the faces whose front side the point ``cam_world`` sees."""
        return np.nonzero(self._normals @ cam_world > self._offsets)[0].tolist()


def _padded(polygons: Sequence[Mat]) -> Mat:
    """Polygons (each N x 3) as one F x V x 3 array, each padded to V vertices with copies
    of its last vertex."""
    v = max((len(p) for p in polygons), default=0)
    out = np.empty((len(polygons), v, 3))
    for k, p in enumerate(polygons):
        out[k, : len(p)] = p
        out[k, len(p) :] = p[-1]
    return out


@dataclass(frozen=True, eq=False)
class Placed:
    """A solid built once in a body frame and placed at ``T_world_body`` (robot bodies:
    moved every frame without rebuilding their faces and decals)."""

    solid: Solid
    T_world_body: Mat
    # the body's colour, its faces shaded as placed (the light stays put as the body
    # turns: as ``box_solid``/``prism_solid`` shade it); None: the faces' own colours
    tint: BGR | None = None
    # face inks by gray, made once: every camera seeing the body at this pose shares them
    _inks: dict[bool, list[Ink]] = field(default_factory=dict, init=False, repr=False)
    _center: list[Mat] = field(default_factory=list, init=False, repr=False)

    @property
    def name(self) -> str:
        return self.solid.name

    @property
    def center(self) -> Mat:
        """The body's centre in the world (made once, for every camera)."""
        if not self._center:
            T = self.T_world_body
            self._center.append(T[:3, :3] @ self.solid.center + T[:3, 3])
        return self._center[0]


@dataclass(frozen=True, eq=False)
class Mesh:
    """Flat polygons drawn in the order given, culled and projected together (a room's
    floor and walls: one pass instead of one per face). Build it with ``mesh_of``."""

    verts: Mat  # F x V x 3
    normals: Mat  # F x 3; a zero row: seen from both sides
    offsets: Mat  # F; -inf: seen from both sides
    colors: tuple[BGR, ...]


def mesh_of(layers: Sequence[Polygon | Solid | Decal]) -> list[Polygon | Solid | Decal | Mesh]:
    """``layers`` with every run of polygons and decal-less solids merged into one ``Mesh``
    (drawn the same: faces in the same order, back faces culled)."""
    out: list[Polygon | Solid | Decal | Mesh] = []
    run: list[Polygon] = []
    for layer in layers:
        if isinstance(layer, Polygon):
            run.append(layer)
        elif isinstance(layer, Solid) and not layer.decals:
            run.extend(layer.faces)
        else:
            if run:
                out.append(_mesh(run))
                run = []
            out.append(layer)
    if run:
        out.append(_mesh(run))
    return out


def _mesh(faces: Sequence[Polygon]) -> Mesh:
    verts = _padded([f.points for f in faces])
    normals = np.array([f.normal if f.normal is not None else (0.0, 0.0, 0.0) for f in faces],
                       np.float64)  # fmt: skip
    offsets = np.array([float(f.normal @ f.points[0]) if f.normal is not None else -np.inf
                        for f in faces])  # fmt: skip
    return Mesh(verts, normals, offsets, tuple(f.color for f in faces))


@dataclass(frozen=True, eq=False)
class SceneGeometry:
    """Everything visible at one instant, in the world frame.

    ``background`` layers (floor, room walls, floor-lying decals) are drawn first, in the
    order given; ``items`` are depth-sorted far to near. ``static_layers``: the first so
    many background layers are the same objects, unchanged, on every call (a fixed
    camera reuses its drawing of them).
    """

    background_color: BGR = (40, 40, 40)
    background: Sequence[Polygon | Solid | Decal | Mesh] = ()
    items: Sequence[Solid | Decal | Placed] = ()
    # Optional world box (x0, y0, z0, x1, y1, z1) holding everything: a wide lens looking
    # at it from outside only needs rays up to the box's angular size (a smaller, faster
    # intermediate image); None: rays up to MAX_RAY_ANGLE.
    bounds: tuple[float, float, float, float, float, float] | None = None
    static_layers: int = 0


_BOX_CORNERS = np.array([[i, j, k] for k in (-1, 1) for j in (-1, 1) for i in (-1, 1)], float)
# Corner index = (i>0) + 2 (j>0) + 4 (k>0); faces counter-clockwise seen from outside.
_BOX_FACES = np.array(
    [(1, 3, 7, 5), (0, 4, 6, 2), (2, 6, 7, 3), (0, 1, 5, 4), (4, 5, 7, 6), (0, 2, 3, 1)]
)
_BOX_NORMALS = np.array(
    [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)], float
)


def _shades(color: BGR, normals: Mat) -> list[BGR]:
    k = 0.6 + 0.4 * np.maximum(0.0, normals @ _LIGHT)
    rgb = np.round(np.outer(k, np.asarray(color, dtype=np.float64))).astype(int).tolist()
    return [(c[0], c[1], c[2]) for c in rgb]


def box_solid(
    name: str,
    center_xy: Sequence[float],
    size: Sequence[float],
    yaw: float = 0.0,
    z0: float = 0.0,
    color: BGR = (0, 0, 200),
    decals: Sequence[Decal] = (),
) -> Solid:
    """An upright cuboid standing at height ``z0``, its footprint centred at ``center_xy``."""
    half = np.asarray(size, dtype=np.float64) / 2.0
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    ctr = np.array([float(center_xy[0]), float(center_xy[1]), z0 + half[2]])
    pts = ((_BOX_CORNERS * half) @ R.T + ctr)[_BOX_FACES]  # 6 x 4 x 3
    normals = _BOX_NORMALS @ R.T
    cols = _shades(color, normals)
    faces = [Polygon(pts[f], cols[f], normals[f]) for f in range(6)]
    return Solid(name, faces, tuple(decals), ctr)


def prism_solid(
    name: str,
    center_xy: Sequence[float],
    radius: float,
    height: float,
    color: BGR,
    sides: int = 8,
    z0: float = 0.0,
    yaw: float = 0.0,
    decals: Sequence[Decal] = (),
) -> Solid:
    """A regular prism approximating a cylinder (robot bodies)."""
    angles = yaw + (np.arange(sides) + 0.5) * (2 * math.pi / sides)
    ring = np.column_stack(
        [center_xy[0] + radius * np.cos(angles), center_xy[1] + radius * np.sin(angles)]
    )
    lo = np.column_stack([ring, np.full(sides, z0)])
    hi = np.column_stack([ring, np.full(sides, z0 + height)])
    k2 = (np.arange(sides) + 1) % sides
    sides_pts = np.stack([lo, lo[k2], hi[k2], hi], axis=1)  # sides x 4 x 3
    mid = angles + math.pi / sides
    normals = np.column_stack([np.cos(mid), np.sin(mid), np.zeros(sides)])
    up = np.array([0.0, 0.0, 1.0])
    cols = _shades(color, np.vstack([up, normals]))
    faces = [Polygon(hi, cols[0], up)]
    faces += [Polygon(sides_pts[k], cols[k + 1], normals[k]) for k in range(sides)]
    ctr = np.array([center_xy[0], center_xy[1], z0 + height / 2])
    return Solid(name, faces, tuple(decals), ctr)


_LIGHT = np.array([0.35, 0.25, 0.9]) / np.linalg.norm([0.35, 0.25, 0.9])


def shade(color: BGR, normal: Mat) -> BGR:
    """Lambert shading under one fixed light plus ambient, so faces of a box differ."""
    k = 0.6 + 0.4 * max(0.0, float(np.dot(normal, _LIGHT)))
    return (round(color[0] * k), round(color[1] * k), round(color[2] * k))


# --- view (per camera, cached) -------------------------------------------------------
@dataclass(eq=False)
class _View:
    """Ideal pinhole the polygons are drawn into, and the remap to the real lens."""

    K: Mat
    width: int
    height: int
    planes: Mat  # 5x3 clipping planes n.p >= c (rows: n; see _clip)
    offsets: Mat
    maps: tuple[Any, Any] | None  # None: no distortion, the pinhole image is the output
    valid: Image | None  # output pixels whose ray is inside MAX_RAY_ANGLE
    # the planes scaled to unit normals: signed distances (m) for bounding-sphere culling
    unit_planes: Mat = field(init=False, repr=False)
    unit_offsets: Mat = field(init=False, repr=False)

    unit_list: list[tuple[float, float, float, float]] = field(init=False, repr=False)
    plane_list: list[tuple[list[float], float]] = field(init=False, repr=False)
    intrinsics: tuple[float, float, float, float, float] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.plane_list = list(zip(self.planes.tolist(), self.offsets.tolist(), strict=True))
        (fx, sk, cx), (_, fy, cy), _ = self.K.tolist()
        self.intrinsics = (fx, sk, cx, fy, cy)
        norms = np.linalg.norm(self.planes, axis=1)
        self.unit_planes = self.planes / norms[:, None]
        self.unit_offsets = self.offsets / norms
        self.unit_list = [(a, b, c, o) for (a, b, c), o in
                          zip(self.unit_planes.tolist(), self.unit_offsets.tolist(), strict=True)]


# Views by lens (not by object): every World builds new CameraModel objects, and a lens map
# takes ~0.3 s to build. Bounded: the oldest view goes when there are more than 16.
_VIEWS: dict[tuple[Any, ...], _View] = {}
_MAX_VIEWS = 16


def _lens_key(camera: CameraModel) -> tuple[Any, ...]:
    return (camera.model, camera.width, camera.height, camera.K.tobytes(), camera.dist.tobytes())


_BY_CAMERA: dict[tuple[int, float], tuple[CameraModel, Any]] = {}  # per frame look-ups


def _per_camera(camera: CameraModel, key: float, make: Any) -> Any:
    """``make()`` for this camera object, kept (with the object: its id stays its own)."""
    hit = _BY_CAMERA.get((id(camera), key))
    if hit is not None and hit[0] is camera:
        return hit[1]
    value = make()
    if len(_BY_CAMERA) >= 64:
        _BY_CAMERA.clear()
    _BY_CAMERA[(id(camera), key)] = (camera, value)
    return value


def has_distortion(camera: CameraModel) -> bool:
    """Does the lens bend lines (then frames go through a remap)?"""
    return bool(_per_camera(camera, -1.0, lambda: camera.model == "fisheye"
                            or bool(np.any(camera.dist != 0))))  # fmt: skip


def _frustum(K: Mat, width: int, height: int, margin: float = 2.0) -> tuple[Mat, Mat]:
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    u0, u1, v0, v1 = -margin, width - 1 + margin, -margin, height - 1 + margin
    planes = np.array(
        [
            [0.0, 0.0, 1.0],  # z >= near
            [fx, K[0, 1], cx - u0],  # u >= u0
            [-fx, -K[0, 1], u1 - cx],  # u <= u1
            [0.0, fy, cy - v0],  # v >= v0
            [0.0, -fy, v1 - cy],  # v <= v1
        ]
    )
    offsets = np.array([NEAR_M, 0.0, 0.0, 0.0, 0.0])
    return planes, offsets


def _needed_angle(T_world_cam: Mat, bounds: tuple[float, ...] | None) -> float:
    """Largest ray angle from the optical axis that can see anything in ``bounds``, rounded
    up to 4 degrees (so that a moving camera reuses a few cached views)."""
    if bounds is None:
        return MAX_RAY_ANGLE
    x0, y0, z0, x1, y1, z1 = bounds
    corners = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)])
    T = _inv(T_world_cam)
    pc = corners @ T[:3, :3].T + T[:3, 3]
    if (pc[:, 2] <= 1e-6).any():
        return MAX_RAY_ANGLE
    # The rays within an angle of the axis form a convex cone: if it holds the box's
    # corners it holds the box.
    ang = float(np.max(np.arctan2(np.hypot(pc[:, 0], pc[:, 1]), pc[:, 2])))
    step = math.radians(4.0)
    return min(MAX_RAY_ANGLE, math.ceil((ang + math.radians(1.0)) / step) * step)


def _view(camera: CameraModel, max_angle: float = MAX_RAY_ANGLE) -> _View:
    view: _View = _per_camera(camera, max_angle, lambda: _lens_view(camera, max_angle))
    return view


def _lens_view(camera: CameraModel, max_angle: float) -> _View:
    if not has_distortion(camera):
        max_angle = MAX_RAY_ANGLE  # a pinhole view is the image itself
    key = (*_lens_key(camera), round(max_angle, 6))
    view = _VIEWS.get(key)
    if view is not None:
        return view
    if camera.width is None or camera.height is None:
        raise MarkerServoError(
            "a simulated camera needs an image size; give width and height in its intrinsics"
        )
    w, h = camera.width, camera.height
    if not has_distortion(camera):
        planes, offsets = _frustum(camera.K, w, h)
        view = _View(camera.K.copy(), w, h, planes, offsets, None, None)
    else:
        view = _distorted_view(camera, w, h, max_angle)
    if len(_VIEWS) >= _MAX_VIEWS:
        del _VIEWS[next(iter(_VIEWS))]
    _VIEWS[key] = view
    return view


def _plumb_bob(camera: CameraModel, xy: Mat) -> Mat:
    """OpenCV's rational + tangential model in NumPy (``cv2.projectPoints`` is ~20x slower
    on a whole image of points, and the maps are built from it at start-up)."""
    d = np.zeros(8)
    d[: camera.dist.size] = camera.dist
    k1, k2, p1, p2, k3, k4, k5, k6 = d
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    K = camera.K
    return np.column_stack([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]])


def _forward(camera: CameraModel, xy: Mat) -> Mat:
    return _plumb_bob(camera, xy) if camera.model == "plumb_bob" else camera.distort_normalized(xy)


def _gauss_newton(camera: CameraModel, xy: Mat, pix: Mat, iterations: int) -> tuple[Mat, Mat]:
    """Polish rays so that the forward lens model reproduces ``pix``; (xy, residual px)."""
    eps = 1e-7
    dx_, dy_ = np.array([eps, 0.0]), np.array([0.0, eps])
    for _ in range(iterations):
        f0 = _forward(camera, xy)
        err = f0 - pix
        jx = (_forward(camera, xy + dx_) - f0) / eps
        jy = (_forward(camera, xy + dy_) - f0) / eps
        det = jx[:, 0] * jy[:, 1] - jy[:, 0] * jx[:, 1]
        det = np.where(np.abs(det) < 1e-12, 1e-12, det)
        dx = (jy[:, 1] * err[:, 0] - jy[:, 0] * err[:, 1]) / det
        dy = (-jx[:, 1] * err[:, 0] + jx[:, 0] * err[:, 1]) / det
        xy = xy - np.column_stack([dx, dy])
    resid = np.linalg.norm(_forward(camera, xy) - pix, axis=1)
    return xy, resid


_GRID = 8  # solve the inverse lens map on a coarse grid first (a good start for Newton)


def _distorted_view(camera: CameraModel, w: int, h: int, max_angle: float = MAX_RAY_ANGLE) -> _View:
    gw, gh = (w - 1) // _GRID + 3, (h - 1) // _GRID + 3
    gu, gv = np.meshgrid(np.arange(gw) * float(_GRID), np.arange(gh) * float(_GRID))
    gpix = np.column_stack([gu.ravel(), gv.ravel()])
    if camera.model == "plumb_bob":
        check = gpix[:: max(1, len(gpix) // 50)]
        xy0 = camera.undistort_points(check)
        if not np.allclose(_plumb_bob(camera, xy0), camera.distort_normalized(xy0), atol=1e-6):
            raise MarkerServoError("internal: the NumPy lens model disagrees with OpenCV's")
    gxy = camera.undistort_points(gpix)
    gxy = np.where(np.isfinite(gxy), gxy, 0.0)
    gxy, _ = _gauss_newton(camera, gxy, gpix, 4)
    uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    su, sv = (uu / _GRID).astype(np.float32), (vv / _GRID).astype(np.float32)

    def up(a: Mat) -> Mat:
        grid = np.ascontiguousarray(a.reshape(gh, gw).astype(np.float32))
        return np.asarray(cv2.remap(grid, su, sv, cv2.INTER_LINEAR), dtype=np.float64).ravel()

    pix = np.column_stack([uu.ravel(), vv.ravel()])
    xy, resid = _gauss_newton(camera, np.column_stack([up(gxy[:, 0]), up(gxy[:, 1])]), pix, 2)
    lim = math.tan(min(max_angle, MAX_RAY_ANGLE))
    ok = np.isfinite(xy).all(axis=1) & (np.hypot(xy[:, 0], xy[:, 1]) < lim) & (resid < 0.005)
    if not np.any(ok):
        raise MarkerServoError("camera model maps no pixel to a ray in front of the camera")
    x0, y0 = xy[ok].min(axis=0)
    x1, y1 = xy[ok].max(axis=0)
    # Intermediate focal length: the real one at the centre, reduced so that the pinhole
    # image stays at most three times the output size (wide lenses).
    f = max(camera.fx, camera.fy)
    f = min(f, 3.0 * w / max(x1 - x0, 1e-9), 3.0 * h / max(y1 - y0, 1e-9))
    pw, ph = math.ceil(f * (x1 - x0)) + 3, math.ceil(f * (y1 - y0)) + 3
    K = np.array([[f, 0.0, 1.0 - f * x0], [0.0, f, 1.0 - f * y0], [0.0, 0.0, 1.0]])
    mx = np.where(ok, f * xy[:, 0] + K[0, 2], -10.0).reshape(h, w).astype(np.float32)
    my = np.where(ok, f * xy[:, 1] + K[1, 2], -10.0).reshape(h, w).astype(np.float32)
    m1, m2 = cv2.convertMaps(mx, my, cv2.CV_16SC2)
    planes, offsets = _frustum(K, pw, ph)
    return _View(K, pw, ph, planes, offsets, (m1, m2), ok.reshape(h, w).astype(np.uint8))


# --- drawing ------------------------------------------------------------------------
def _clip(poly: Mat, planes: Mat, offsets: Mat, D: Mat | None = None) -> Mat:
    """Sutherland-Hodgman clipping of a convex polygon (Nx3, camera frame) by n.p >= c
    (``D``: its vertices' values of n.p - c when already known).

    The common cases (all inside, all outside one plane) stay in NumPy; the clipping
    itself runs on Python floats, which is faster than NumPy for a handful of vertices.
    """
    if D is None:
        D = poly @ planes.T - offsets
    lo = D.min(axis=0).tolist()
    if min(lo) >= 0:
        return poly
    if min(D.max(axis=0).tolist()) < 0:
        return poly[:0]
    out = _clip_planes(poly.tolist(), list(zip(planes.tolist(), offsets.tolist(), strict=True)),
                       [k for k, v in enumerate(lo) if v < 0])  # fmt: skip
    return np.array(out) if len(out) >= 3 else poly[:0]


def _clip_planes(
    pts: list[list[float]], planes: list[tuple[list[float], float]], cut: list[int]
) -> list[list[float]]:
    """Sutherland-Hodgman on Python floats by the planes ``cut`` (n.p >= c, in order);
    fewer than three points: nothing is left."""
    for k in cut:
        (n0, n1, n2), c = planes[k]
        d = [n0 * p[0] + n1 * p[1] + n2 * p[2] - c for p in pts]
        if min(d) >= 0:  # an earlier plane cut away all that was outside this one
            continue
        out: list[list[float]] = []
        m = len(pts)
        for i in range(m):
            j = i + 1 if i + 1 < m else 0
            di, dj = d[i], d[j]
            pi = pts[i]
            if di >= 0:
                out.append(pi)
            if (di >= 0) != (dj >= 0):
                s = di / (di - dj)
                pj = pts[j]
                out.append([pi[0] + s * (pj[0] - pi[0]), pi[1] + s * (pj[1] - pi[1]),
                            pi[2] + s * (pj[2] - pi[2])])  # fmt: skip
        pts = out
        if len(pts) < 3:
            return []
    return pts


def _project(K: Mat, pts: Mat) -> Mat:
    p = pts @ K.T
    return p[:, :2] / p[:, 2:3]


Ink = BGR | int  # a BGR colour, or a gray level when drawing one channel

_GRAYS: dict[BGR, int] = {}


def gray_of(color: BGR) -> int:
    """The gray level ``cv2.cvtColor(..., COLOR_BGR2GRAY)`` gives a pixel of ``color``."""
    g = _GRAYS.get(color)
    if g is None:
        if len(_GRAYS) > 1 << 16:  # shaded bodies turning make new colours: stay bounded
            _GRAYS.clear()
        px = np.clip(np.array([[color]]), 0, 255).astype(np.uint8)
        g = int(cv2.cvtColor(px, cv2.COLOR_BGR2GRAY)[0, 0])
        _GRAYS[color] = g
    return g


def _ink(color: BGR, gray: bool) -> Ink:
    return gray_of(color) if gray else color


def _to_gray(img: Image) -> Image:
    return np.asarray(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), dtype=np.uint8)


@dataclass(eq=False)
class _Canvas:
    """One render pass: the intermediate image, its view, and whether it is gray."""

    img: Image
    view: _View
    gray: bool
    fills: int = 0  # polygons and decals drawn
    names: set[str] = field(default_factory=set)  # items that passed culling


def _fill(cv: _Canvas, poly_cam: Mat, ink: Ink) -> None:
    _fill_faces(cv, poly_cam[None], [ink])


def _fill_clipped(cv: _Canvas, poly: Mat, cut: list[int], ink: Ink) -> None:
    """A polygon across the frustum planes ``cut``: clipped in 3D (fillConvexPoly is slow
    on huge off-image polygons, and this measured faster than cutting the projected
    polygon with intersectConvexConvex), projected on floats."""
    view = cv.view
    pts = poly.tolist()
    pts = [p for i, p in enumerate(pts) if p != pts[i - 1]]  # padding copies: the polygon
    pts = _clip_planes(pts, view.plane_list, cut)
    if len(pts) < 3:
        return
    fx, sk, cx, fy, cy = view.intrinsics
    s = _SCALE
    px = [[round(s * ((fx * x + sk * y) / z + cx)), round(s * (fy * y / z + cy))]
          for x, y, z in pts]  # fmt: skip
    cv2.fillConvexPoly(cv.img, np.array(px, np.int32), ink, cv2.LINE_8, _SHIFT)
    cv.fills += 1


def _fill_faces(cv: _Canvas, V: Mat, inks: Sequence[Ink], inside: bool = False) -> None:
    """Faces (F x V x 3, camera frame) in order: those wholly inside the frustum are
    projected in one product, those across its planes clipped one by one (``inside``: all
    are known to be inside)."""
    view = cv.view
    if inside:
        P = V @ view.K.T
        for px, ink in zip(np.round(P[..., :2] / P[..., 2:3] * _SCALE).astype(np.int32), inks,
                           strict=True):  # fmt: skip
            cv2.fillConvexPoly(cv.img, px, ink, cv2.LINE_8, _SHIFT)
        cv.fills += len(inks)
        return
    D = V @ view.planes.T - view.offsets  # F x V x 5
    lo = D.min(axis=1)  # F x 5: the lowest vertex per plane
    whole = (lo.min(axis=1) >= 0).tolist()
    gone = (D.max(axis=1).min(axis=1) < 0).tolist()  # all vertices outside one plane
    sel = [k for k, w in enumerate(whole) if w]
    px = None
    if sel:
        P = V[sel] @ view.K.T
        px = np.round(P[..., :2] / P[..., 2:3] * _SCALE).astype(np.int32)
    j = 0
    for k, w in enumerate(whole):
        if w:
            assert px is not None
            cv2.fillConvexPoly(cv.img, px[j], inks[k], cv2.LINE_8, _SHIFT)
            cv.fills += 1
            j += 1
        elif not gone[k]:
            _fill_clipped(cv, V[k], [p for p, v in enumerate(lo[k].tolist()) if v < 0], inks[k])


def _draw_decal(cv: _Canvas, T_cam_world: Mat, decal: Decal) -> None:
    view, img = cv.view, cv.img
    T_world_plane, wm, hm = _decal_frame(decal)
    T = T_cam_world @ T_world_plane
    hw, hh_ = wm / 2.0, hm / 2.0
    (a0, b0, n0, t0), (a1, b1, n1, t1), (a2, b2, n2, t2) = T[:3].tolist()
    if n0 * t0 + n1 * t1 + n2 * t2 >= 0.0:  # the face normal points away from the camera
        if decal.backing is not None:
            G = T[:3, [0, 1, 3]]
            local = np.array([[-hw, -hh_, 1.0], [hw, -hh_, 1.0], [hw, hh_, 1.0], [-hw, hh_, 1.0]])
            _fill(cv, local @ G.T, _ink(decal.backing, cv.gray))
        return
    # Corners in the camera frame (plain floats: a handful of points, NumPy would be slower).
    corners = [
        (a0 * u + b0 * v + t0, a1 * u + b1 * v + t1, a2 * u + b2 * v + t2)
        for u, v in ((-hw, hh_), (hw, hh_), (hw, -hh_), (-hw, -hh_))
    ]
    fx, sk, cx, fy, cy = view.intrinsics
    if min(c[2] for c in corners) > NEAR_M:
        us = [(fx * x + sk * y) / z + cx for x, y, z in corners]
        vs = [fy * y / z + cy for _, y, z in corners]
        px: Mat | None = None
        lo0, lo1, hi0, hi1 = min(us), min(vs), max(us), max(vs)
    else:
        poly = _clip(np.array(corners), view.planes, view.offsets)
        if len(poly) < 3:
            return
        px = _project(view.K, poly)
        (lo0, lo1), (hi0, hi1) = px.min(axis=0).tolist(), px.max(axis=0).tolist()
    x0 = max(math.floor(lo0), 0)
    y0 = max(math.floor(lo1), 0)
    x1 = min(math.ceil(hi0) + 1, view.width)
    y1 = min(math.ceil(hi1) + 1, view.height)
    if x1 <= x0 or y1 <= y0:
        return
    cv.fills += 1
    depth = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    tex = decal.texture_for(fx / max(depth, 1e-6), cv.gray)
    th, tw = tex.shape[:2]
    # Texture pixel (u, v) -> plane point (X, Y): pixel centres at integers, edges at
    # -0.5, so X = (u + 0.5) sx - hw and Y = hh - (v + 0.5) sy. H = K [r1 r2 t] A, and the
    # ROI origin shifts the principal point (on floats: a few products, NumPy is slower).
    sx, sy = wm / tw, hm / th
    ax, ay = sx / 2 - hw, hh_ - sy / 2
    g = [(a * sx, -b * sy, a * ax + b * ay + tt) for a, b, tt in ((a0, b0, t0), (a1, b1, t1),
                                                                  (a2, b2, t2))]  # fmt: skip
    ux, uy = cx - x0, cy - y0
    M = np.array([
        [fx * g[0][j] + sk * g[1][j] + ux * g[2][j] for j in range(3)],
        [fy * g[1][j] + uy * g[2][j] for j in range(3)],
        g[2],
    ])  # fmt: skip
    roi = img[y0:y1, x0:x1]
    if px is None:
        cv2.warpPerspective(
            tex, M, (x1 - x0, y1 - y0), dst=roi, flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_TRANSPARENT,
        )  # fmt: skip
        return
    # Part of the plane is behind the camera: the homography maps those pixels too (with
    # w < 0), so restrict the warp to the clipped polygon.
    tmp = roi.copy()
    cv2.warpPerspective(
        tex, M, (x1 - x0, y1 - y0), dst=tmp, flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_TRANSPARENT,
    )  # fmt: skip
    mask = np.zeros(roi.shape[:2], np.uint8)
    pts = np.round((px - [x0, y0]) * _SCALE).astype(np.int32)
    cv2.fillConvexPoly(mask, pts, 255, cv2.LINE_8, _SHIFT)
    cv2.copyTo(tmp, mask, roi)


def _inks_of(solid: Solid, placed: Placed | None, gray: bool) -> list[Ink]:
    """Every face's ink (a placed body's faces shaded as it is turned), made once."""
    cache = solid._inks if placed is None or placed.tint is None else placed._inks
    inks = cache.get(gray)
    if inks is None:
        if placed is not None and placed.tint is not None:
            cols = _shades(placed.tint, solid._normals @ placed.T_world_body[:3, :3].T)
            # a turning body has new shades every frame: their grays in one conversion
            # (``gray_of`` would convert and keep each new colour on its own)
            inks = (np.asarray(cv2.cvtColor(np.clip(np.array([cols]), 0, 255).astype(np.uint8),
                                            cv2.COLOR_BGR2GRAY)).reshape(-1).tolist()
                    if gray else list(cols))  # fmt: skip
        else:
            inks = [_ink(f.color, gray) for f in solid.faces]
        cache[gray] = inks
    return inks


def _draw_solid(
    cv: _Canvas, T_cam_body: Mat, solid: Solid, placed: Placed | None = None, inside: bool = False
) -> None:
    R, t = T_cam_body[:3, :3], T_cam_body[:3, 3]
    # faces seen from the front
    ids = np.nonzero(solid._normals @ -(t @ R) > solid._offsets)[0].tolist()
    if ids:
        inks = _inks_of(solid, placed, cv.gray)
        _fill_faces(cv, solid._verts[ids] @ R.T + t, [inks[k] for k in ids], inside)
    for d in solid.decals:
        _draw_decal(cv, T_cam_body, d)


Item = Polygon | Solid | Decal | Placed | Mesh


def _draw_mesh(cv: _Canvas, T_cam_world: Mat, mesh: Mesh) -> None:
    R, t = T_cam_world[:3, :3], T_cam_world[:3, 3]
    idx = np.nonzero(mesh.normals @ -(t @ R) > mesh.offsets)[0]  # front faces
    if len(idx):
        cols, gray = mesh.colors, cv.gray
        _fill_faces(cv, mesh.verts[idx] @ R.T + t, [_ink(cols[k], gray) for k in idx.tolist()])


def _draw_item(cv: _Canvas, T_cam_world: Mat, item: Item, inside: bool = False) -> None:
    """Draw one item (``inside``: its bounding sphere is known to be inside the view)."""
    if isinstance(item, Mesh):
        _draw_mesh(cv, T_cam_world, item)
    elif isinstance(item, Polygon):
        R, t = T_cam_world[:3, :3], T_cam_world[:3, 3]
        if item.normal is not None:
            cam_w = -(t @ R)  # camera centre in the world
            if float(item.normal @ (cam_w - item.points[0])) <= 0:
                return
        _fill_faces(cv, (item.points @ R.T + t)[None], [_ink(item.color, cv.gray)])
    elif isinstance(item, Solid):
        _draw_solid(cv, T_cam_world, item, None, inside)
    elif isinstance(item, Placed):
        _draw_solid(cv, T_cam_world @ item.T_world_body, item.solid, item, inside)
    else:
        _draw_decal(cv, T_cam_world, item)


def _center(item: Item) -> Mat:
    """Where an item is for the painter's order (as the bounding sphere's centre)."""
    if isinstance(item, Solid):
        return item.center
    if isinstance(item, Placed):
        return item.center
    if isinstance(item, Mesh | Polygon):
        return _bound(item)[0]
    return _decal_frame(item)[0][:3, 3]


def _bound(item: Item) -> tuple[Mat, float]:
    """World bounding sphere (centre, radius) of an item (a mesh: never culled)."""
    if isinstance(item, Mesh):
        return np.zeros(3), math.inf
    if isinstance(item, Solid):
        return item.center, item.radius
    if isinstance(item, Placed):
        return item.center, item.solid.radius
    if isinstance(item, Polygon):
        c = item.points.mean(axis=0)
        return c, float(np.max(np.linalg.norm(item.points - c, axis=1)))
    return _decal_frame(item)[0][:3, 3], _decal_radius(item)


OUT, ACROSS, INSIDE = 0, 1, 2  # where an item's bounding sphere is against the view
_TOL = 1e-6  # m: inside by this much, so that rounding cannot put a vertex outside


def _in_view(view: _View, T_cam_world: Mat, items: Sequence[Item]) -> list[int]:
    """Where each item's bounding sphere is: OUT (wholly outside one frustum plane: it
    holds nothing that could be drawn, so culling it changes no pixel), INSIDE (inside all:
    no face needs clipping) or ACROSS."""
    bounds = [_bound(it) for it in items]
    if len(items) > 8:  # many: one product
        centers = np.array([b[0] for b in bounds])
        radii = np.array([b[1] for b in bounds])[:, None]
        c = centers @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
        d = c @ view.unit_planes.T - view.unit_offsets
        seen = np.all(d >= -radii - _TOL, axis=1)
        return (seen.astype(int) + np.all(d >= radii + _TOL, axis=1)).tolist()
    (r0, r1, r2, t0), (r3, r4, r5, t1), (r6, r7, r8, t2), _ = T_cam_world.tolist()
    planes = view.unit_list
    out = []
    for ctr, rad in bounds:
        if rad == math.inf:
            out.append(ACROSS)
            continue
        x, y, z = ctr.tolist()
        cx, cy, cz = r0 * x + r1 * y + r2 * z + t0, r3 * x + r4 * y + r5 * z + t1, \
            r6 * x + r7 * y + r8 * z + t2  # fmt: skip
        near = min(a * cx + b * cy + c * cz - o for a, b, c, o in planes)
        out.append(OUT if near < -rad - _TOL else INSIDE if near >= rad + _TOL else ACROSS)
    return out


_BACKGROUNDS: dict[tuple[int, int, Ink], Image] = {}


def _blank(w: int, h: int, ink: Ink, gray: bool) -> Image:
    key = (w, h, ink)
    bg = _BACKGROUNDS.get(key)
    if bg is None:
        bg = np.empty((h, w) if gray else (h, w, 3), np.uint8)
        bg[:] = ink
        _BACKGROUNDS[key] = bg
    return bg.copy()


# A fixed camera draws the same static layers every frame: the second time a camera pose
# and the same layer objects come by, the drawing of them is kept (with the layers, so
# that their ids stay theirs) and copied instead of drawn again.
_STATIC: dict[tuple[Any, ...], tuple[Image, tuple[Any, ...]]] = {}
_STATIC_SEEN: dict[tuple[Any, ...], tuple[Any, ...]] = {}
_MAX_STATIC = 8


def _remember(store: dict[tuple[Any, ...], Any], key: tuple[Any, ...], value: Any) -> None:
    if len(store) >= _MAX_STATIC:
        del store[next(iter(store))]
    store[key] = value


def _draw_layers(cv: _Canvas, T_cam_world: Mat, layers: Sequence[Item], cull: bool) -> None:
    if not layers:
        return
    if cull and not all(isinstance(it, Mesh) for it in layers):  # a mesh culls by face
        where = _in_view(cv.view, T_cam_world, layers)
    else:
        where = [ACROSS] * len(layers)
    for layer, w in zip(layers, where, strict=True):
        if w != OUT:
            cv.names.add(item_name(layer))
            _draw_item(cv, T_cam_world, layer, w == INSIDE)


def _background(
    view: _View, T_world_cam: Mat, T_cam_world: Mat, geometry: SceneGeometry, gray: bool,
    cull: bool,
) -> _Canvas:  # fmt: skip
    """A canvas with the background layers drawn (the static ones from the cache when the
    camera stood there before)."""
    ink = _ink(geometry.background_color, gray)
    n = min(geometry.static_layers, len(geometry.background))
    static = tuple(geometry.background[:n])
    key = (id(view), T_world_cam.tobytes(), tuple(map(id, static)), gray, ink, cull) if n else None
    hit = _STATIC.get(key) if key is not None else None
    if hit is not None:
        cv = _Canvas(hit[0].copy(), view, gray)
    else:
        cv = _Canvas(_blank(view.width, view.height, ink, gray), view, gray)
        _draw_layers(cv, T_cam_world, static, cull)
        if key is not None:
            if key in _STATIC_SEEN:
                _remember(_STATIC, key, (cv.img.copy(), (static, view)))
            else:
                _remember(_STATIC_SEEN, key, (static, view))
    _draw_layers(cv, T_cam_world, geometry.background[n:], cull)
    return cv


def render_clean(
    camera: CameraModel, T_world_cam: Mat, geometry: SceneGeometry, gray: bool = False,
    cull: bool = True,
) -> Image:  # fmt: skip
    """The noise-free image the camera sees (BGR uint8, distortion applied; ``gray``: one
    channel, as ``cv2.cvtColor(..., COLOR_BGR2GRAY)`` of the BGR image, at a third of the
    cost). ``cull``: skip items whose bounding sphere is outside the view (no pixel
    changes; off only to test that)."""
    return _render(camera, T_world_cam, geometry, gray, cull).img


@dataclass(frozen=True)
class RenderCount:
    """What one render drew: the items that passed culling (``item_name``) and the
    polygons and decals it filled."""

    names: frozenset[str]
    fills: int


def item_name(item: Item) -> str:
    """A solid's name, ``marker <id>`` for a marker, else the kind of item."""
    if isinstance(item, Solid | Placed):
        return item.name
    if isinstance(item, MarkerDecal):
        return f"marker {item.marker_id}"
    return type(item).__name__.lower()


def render_counted(
    camera: CameraModel, T_world_cam: Mat, geometry: SceneGeometry, gray: bool = False,
    cull: bool = True,
) -> tuple[Image, RenderCount]:  # fmt: skip
    """``render_clean`` and what it drew (tests and benchmarks: culling at work)."""
    cv = _render(camera, T_world_cam, geometry, gray, cull)
    return cv.img, RenderCount(frozenset(cv.names), cv.fills)


def _render(
    camera: CameraModel, T_world_cam: Mat, geometry: SceneGeometry, gray: bool, cull: bool
) -> _Canvas:
    angle = _needed_angle(T_world_cam, geometry.bounds) if has_distortion(camera) else MAX_RAY_ANGLE
    view = _view(camera, angle)
    T_cam_world = _inv(T_world_cam)
    cv = _background(view, T_world_cam, T_cam_world, geometry, gray, cull)
    items = geometry.items
    if items:
        cx, cy, cz = T_world_cam[:3, 3].tolist()
        d2 = [(x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2
              for x, y, z in (_center(it).tolist() for it in items)]  # fmt: skip
        where = _in_view(view, T_cam_world, items) if cull else [ACROSS] * len(items)
        # far to near; sorted() is stable, so culling leaves the others' order as it was
        order = sorted(range(len(items)), key=lambda i: -d2[i])
        for i in order:
            if where[i] != OUT:
                cv.names.add(item_name(items[i]))
                _draw_item(cv, T_cam_world, items[i], where[i] == INSIDE)
    if view.maps is None:
        return cv
    assert camera.width is not None and camera.height is not None
    ink = _ink(geometry.background_color, gray)
    out = cv2.remap(
        cv.img, view.maps[0], view.maps[1], cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT, borderValue=ink,
    )  # fmt: skip
    cv.img = np.asarray(out, dtype=np.uint8)
    return cv


def _inv(T: Mat) -> Mat:
    Rt = T[:3, :3].T
    out = np.zeros((4, 4))
    out[:3, :3] = Rt
    out[:3, 3] = -Rt @ T[:3, 3]
    out[3, 3] = 1.0
    return out


# --- image effects --------------------------------------------------------------------
@dataclass(frozen=True)
class Effects:
    """Image effects, each off by default; all randomness comes from the caller's rng.

    Lighting: out = 255 ((contrast (in - 127.5) + 127.5 + brightness) / 255) ^ gamma.
    ``lighting_swing`` makes the brightness change over a run: brightness(t) = brightness
    + swing sin(2 pi t / lighting_period + lighting_phase) (clouds, a door, the camera's
    auto exposure hunting; see ``at``). ``exposure`` > 0 turns on motion blur (the world
    averages ``blur_samples`` renders over the exposure); ``jpeg_quality`` re-encodes the
    frame (compression artefacts).
    """

    noise_sigma: float = 0.0
    brightness: float = 0.0
    contrast: float = 1.0
    gamma: float = 1.0
    exposure: float = 0.0
    blur_samples: int = 4
    jpeg_quality: int | None = None
    lighting_swing: float = 0.0
    lighting_period: float = 30.0
    lighting_phase: float = 0.0

    def __post_init__(self) -> None:
        checks = (
            ("noise_sigma", self.noise_sigma >= 0),
            ("lighting_swing", self.lighting_swing >= 0),
            ("lighting_period", self.lighting_period > 0),
            ("contrast", self.contrast > 0),
            ("gamma", self.gamma > 0),
            ("exposure", self.exposure >= 0),
            ("blur_samples", self.blur_samples >= 1),
            ("jpeg_quality", self.jpeg_quality is None or 1 <= self.jpeg_quality <= 100),
        )
        for name, ok in checks:
            if not ok:
                raise MarkerServoError(
                    f"effects.{name} has an invalid value ({getattr(self, name)})"
                )

    @property
    def lighting(self) -> bool:
        return self.brightness != 0 or self.contrast != 1 or self.gamma != 1

    def at(self, t: float) -> Effects:
        """The effects of a frame captured at ``t`` (the brightness of a changing light;
        rounded to 1/4 level so that the lighting tables stay few)."""
        if self.lighting_swing == 0:
            return self
        b = self.brightness + self.lighting_swing * math.sin(
            2 * math.pi * t / self.lighting_period + self.lighting_phase
        )
        return replace(self, brightness=round(4 * b) / 4, lighting_swing=0.0)


@lru_cache(maxsize=64)
def _lut(brightness: float, contrast: float, gamma: float) -> Image:
    x = np.arange(256, dtype=np.float64)
    y = np.clip(contrast * (x - 127.5) + 127.5 + brightness, 0, 255) / 255.0
    return np.asarray(np.round(255.0 * y**gamma), dtype=np.uint8)


_NOISE_PAD = 32
_NOISE_BANK = 4
# Noise frames are at most this many pixels each way; a larger image repeats them (a 4K
# bank would take seconds to draw and, as float32, gigabytes at 8K).
_NOISE_TILE = 2048


@lru_cache(maxsize=4)  # ~8 MB each at 640x480
def _noise_bank(h: int, w: int, sigma: float, seed: int) -> tuple[Image, Image]:
    """Gaussian noise frames (a fixed seed: each frame picks two of them at offsets drawn
    from the caller's rng), split into positive and negative parts for saturating
    uint8 add/subtract (much faster than int16 arithmetic on every frame)."""
    rng = np.random.default_rng(seed)
    shape = (h + _NOISE_PAD, w + _NOISE_PAD, 3)
    pos = np.empty((_NOISE_BANK, *shape), np.uint8)
    neg = np.empty((_NOISE_BANK, *shape), np.uint8)
    for k in range(_NOISE_BANK):  # a frame at a time: the same draws, a quarter the memory
        n = rng.standard_normal(shape, np.float32)
        n *= np.float32(sigma)
        np.clip(np.round(n, out=n), -255, 255, out=n)
        pos[k] = np.maximum(n, 0)
        neg[k] = np.maximum(-n, 0)
    return pos, neg


@lru_cache(maxsize=4)
def _gray_noise_bank(h: int, w: int, sigma: float, seed: int) -> tuple[Image, Image]:
    """The colour bank's frames as gray: the gray of a noisy BGR pixel is the gray of the
    pixel plus the gray of the noise (while nothing saturates), so a gray frame is
    ``cvtColor`` of the colour one to within a level, for the same rng draws."""
    pos, neg = _noise_bank(h, w, sigma, seed)
    return _gray_stack(pos), _gray_stack(neg)


def _gray_stack(bank: Image) -> Image:
    return np.stack([_to_gray(np.ascontiguousarray(f)) for f in bank])


def _noise(bank: Image, k: int, dy: int, dx: int, h: int, w: int) -> Image:
    """An h x w window of noise frame ``k`` at offset (dy, dx), tiled when the image is
    larger than the frame."""
    tile = bank[k]
    th, tw = tile.shape[0] - _NOISE_PAD, tile.shape[1] - _NOISE_PAD
    if h <= th and w <= tw:
        return tile[dy : dy + h, dx : dx + w]
    reps = (-(-h // th), -(-w // tw), *((1,) * (tile.ndim - 2)))
    return np.ascontiguousarray(np.tile(tile[dy : dy + th, dx : dx + tw], reps)[:h, :w])


def apply_effects(img: Image, effects: Effects | None, rng: np.random.Generator | None) -> Image:
    """Lighting, sensor noise and compression, in that order. Deterministic given ``rng``.
    A gray image (HxW) gets the gray of what a BGR one would (the same rng draws)."""
    if effects is None:
        return img
    if effects.lighting:
        img = np.asarray(
            cv2.LUT(img, _lut(effects.brightness, effects.contrast, effects.gamma)), dtype=np.uint8
        )
    if effects.noise_sigma > 0:
        if rng is None:
            rng = np.random.default_rng(0)  # deterministic even when the caller gives none
        h, w = img.shape[:2]
        bank_h, bank_w = min(h, _NOISE_TILE), min(w, _NOISE_TILE)
        bank = _gray_noise_bank if img.ndim == 2 else _noise_bank
        pos, neg = bank(bank_h, bank_w, float(effects.noise_sigma), 0)
        k1, k2, dx1, dy1, dx2, dy2 = rng.integers(0, _NOISE_PAD, 6).tolist()
        k1 %= _NOISE_BANK
        k2 = (k2 + 1 + k1) % _NOISE_BANK
        img = np.ascontiguousarray(img)
        cv2.add(img, _noise(pos, k1, dy1, dx1, h, w), dst=img)
        cv2.subtract(img, _noise(neg, k2, dy2, dx2, h, w), dst=img)
    if effects.jpeg_quality is not None:
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(effects.jpeg_quality)])
        if ok:
            mode = cv2.IMREAD_GRAYSCALE if img.ndim == 2 else cv2.IMREAD_COLOR
            img = np.asarray(cv2.imdecode(buf, mode), dtype=np.uint8)
    return img


def render_view(
    camera: CameraModel,
    T_world_cam: Mat,
    geometry: SceneGeometry,
    effects: Effects | None = None,
    rng: np.random.Generator | None = None,
    gray: bool = False,
) -> Image:
    """Render what ``camera`` at ``T_world_cam`` sees, with image effects (no motion blur:
    that needs the scene at several instants, see ``World``)."""
    return apply_effects(render_clean(camera, T_world_cam, geometry, gray), effects, rng)


def render_planar(
    camera: CameraModel,
    T_cam_plane: Mat,
    texture: Image,
    size_m: float | tuple[float, float],
    background: BGR = (128, 128, 128),
) -> Image:
    """Render one texture (chessboard, marker sheet) on a plane at ``T_cam_plane``.

    The plane frame is centred on the texture, x right, y up, z out of the face (the
    camera must see the face). ``size_m``: width, or (width, height) in metres.
    """
    tex = texture if texture.ndim == 3 else cv2.cvtColor(texture, cv2.COLOR_GRAY2BGR)
    if isinstance(size_m, tuple):
        wm, hm = size_m
    else:
        wm = float(size_m)
        hm = wm * tex.shape[0] / tex.shape[1]
    decal = TextureDecal(np.asarray(tex, dtype=np.uint8), wm, hm, np.asarray(T_cam_plane))
    geom = SceneGeometry(background_color=background, items=(decal,))
    return render_clean(camera, np.eye(4), geom)


def render_marker(
    camera: CameraModel,
    T_cam_marker: Mat,
    marker_id: int,
    size: float,
    dictionary: str = "DICT_5X5_250",
    background: BGR = (128, 128, 128),
    quiet_cells: float = 1.0,
) -> Image:
    """One marker (black square edge ``size`` m) at ``T_cam_marker`` (tests, benchmarks)."""
    decal = MarkerDecal(marker_id, dictionary, size, np.asarray(T_cam_marker), quiet_cells)
    geom = SceneGeometry(background_color=background, items=(decal,))
    return render_clean(camera, np.eye(4), geom)


def marker_corners(camera: CameraModel, T_cam_marker: Mat, size: float) -> Mat:
    """True corners (TL, TR, BR, BL; distortion applied) of a marker, NaN if behind."""
    h = size / 2.0
    obj = np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])
    pc = obj @ T_cam_marker[:3, :3].T + T_cam_marker[:3, 3]
    return camera.project(pc)
