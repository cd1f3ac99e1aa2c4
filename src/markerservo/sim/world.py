"""The simulated world: robots, markers, objects and cameras, stepped at a fixed rate.

``obs = world.step(command)`` advances one control period (the primary camera's frame
period). Kinematics tick at ``physics_hz`` on a fixed grid of times independent of the
cameras; a frame captured between two ticks sees the last tick's state carried forward
at its velocity. Frames are rendered at their capture instant and delivered ``latency``
seconds later. Behaviours see images and noisy odometry; ``truth()`` is for evaluation.
"""

from __future__ import annotations

import bisect
import math
import time as _time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError
from markerservo.messages import Command, Odometry
from markerservo.pose import rot_z, se3
from markerservo.sim.render import (
    Decal,
    Effects,
    MarkerDecal,
    Mesh,
    Placed,
    Polygon,
    SceneGeometry,
    Solid,
    TextureDecal,
    apply_effects,
    box_solid,
    has_distortion,
    mesh_of,
    prism_solid,
    render_clean,
)
from markerservo.sim.robots import RobotModel, integrate, rate_limit, robot_model
from markerservo.sim.scene import (
    BoxSpec,
    CameraSpec,
    MarkerSpec,
    RobotSpec,
    Scene,
    flat_pose,
    load_scene,
    look_at,
)
from markerservo.sim.sensing import Belief, Profile, Sensing, apply_profile

Mat = NDArray[np.float64]
Image = NDArray[np.uint8]
_EPS = 1e-9


# --- public records -------------------------------------------------------------------
@dataclass(frozen=True)
class RobotState:
    """Ground-truth planar pose in the world and body velocity (base_link)."""

    x: float
    y: float
    theta: float
    v: float = 0.0
    vy: float = 0.0
    w: float = 0.0


@dataclass(frozen=True, eq=False)
class VisibleMarker:
    """A marker fully in view of a camera: true corners (distortion applied) and pose."""

    id: int
    corners: Mat
    T_cam_marker: Mat


@dataclass(frozen=True)
class SimObservation:
    """What one control step hands a behaviour. Cameras without a frame due are absent."""

    time: float
    images: dict[str, Image]
    odometry: Odometry
    stamps: dict[str, float]
    collisions: list[str]
    gripper_holding: str | None = None


@dataclass(frozen=True, eq=False)
class Footprint:
    """A planar shape: a circle (radius > 0) or an oriented rectangle (half sizes)."""

    name: str
    x: float
    y: float
    yaw: float = 0.0
    radius: float = 0.0
    hx: float = 0.0
    hy: float = 0.0
    bound: float = field(init=False, repr=False)  # the bounding circle's radius

    def __post_init__(self) -> None:
        r = self.radius if self.radius > 0 else math.hypot(self.hx, self.hy)
        object.__setattr__(self, "bound", r)

    def overlaps(self, other: Footprint) -> bool:
        return _overlap(self, other)


@dataclass(frozen=True, eq=False)
class Truth:
    """Ground truth for evaluation only (never give it to a behaviour)."""

    time: float
    robots: dict[str, RobotState]
    marker_poses: dict[int, Mat]
    visible: Mapping[str, list[VisibleMarker]]  # per camera, of its last delivered frame
    visible_stamps: dict[str, float]
    held: dict[str, str | None]
    collisions: dict[str, int]
    object_poses: dict[str, Mat]
    footprints: dict[str, Footprint]
    static: tuple[Footprint, ...] = ()

    def footprint_overlap(self, robot: str, margin: float = 0.0) -> list[str]:
        """Names of walls, obstacles, objects and robots the robot's footprint (grown by
        ``margin``) overlaps now."""
        fp = _grow(self.footprints[robot], margin)
        others = [*self.static, *(f for n, f in self.footprints.items() if n != robot)]
        return [o.name for o in others if _overlap(fp, o)]


# --- internal state -----------------------------------------------------------------------
@dataclass(eq=False)
class SimCamera:
    """A camera in the world. Onboard: ``T_base_cam`` set; fixed: ``T_world_cam`` set."""

    name: str
    model: CameraModel
    robot: str | None
    T_base_cam: Mat | None
    T_world_cam: Mat | None
    fps: float
    latency: float
    effects: Effects
    rng: np.random.Generator = field(repr=False, default_factory=np.random.default_rng)
    next_index: int = 1
    color: bool = True  # False: gray frames (HxW), when nothing downstream shows colour
    color_every: int = 1  # with color: captures 1, 1 + n, 1 + 2n ... in colour, the rest gray

    def color_of(self, index: int) -> bool:
        """Whether capture ``index`` (1, 2, ...) is rendered in colour."""
        return self.color and (index - 1) % self.color_every == 0

    @property
    def distorted(self) -> bool:
        return has_distortion(self.model)

    @property
    def period(self) -> float:
        return 1.0 / self.fps


@dataclass(eq=False)
class SimRobot:
    """A robot in the world: its model, true state, command and odometry."""

    name: str
    model: RobotModel
    spec: RobotSpec
    x: float
    y: float
    theta: float
    v: float = 0.0
    vy: float = 0.0
    w: float = 0.0
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    odom: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    odom_vel: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gripper_closed: bool = False
    gripper_timer: float = 0.0
    gripper_goal: str | None = None
    holding: str | None = None
    T_base_held: Mat | None = None
    contacts: frozenset[str] = frozenset()
    collision_count: int = 0
    path_index: int = 1
    path_dir: int = 1
    path_done: bool = False

    @property
    def state(self) -> RobotState:
        return RobotState(self.x, self.y, self.theta, self.v, self.vy, self.w)

    def pose_at(self, dt: float) -> tuple[float, float, float]:
        """Pose ``dt`` seconds after the last tick at the current velocity."""
        if abs(dt) < _EPS:
            return self.x, self.y, self.theta
        return integrate(self.x, self.y, self.theta, self.v, self.vy, self.w, dt)

    def footprint(self, x: float | None = None, y: float | None = None,
                  theta: float | None = None) -> Footprint:  # fmt: skip
        x = self.x if x is None else x
        y = self.y if y is None else y
        th = self.theta if theta is None else theta
        m = self.model
        if m.circular:
            return Footprint(self.name, x, y, th, radius=m.footprint_radius)
        cx = x + m.body_offset * math.cos(th)
        cy = y + m.body_offset * math.sin(th)
        return Footprint(self.name, cx, cy, th, hx=m.footprint_length / 2, hy=m.footprint_width / 2)


@dataclass(eq=False)
class _Object:
    spec: BoxSpec
    x: float
    y: float
    z0: float
    yaw: float

    @property
    def T_world(self) -> Mat:
        return se3(rot_z(self.yaw), [self.x, self.y, self.z0])


def _T_world_base(x: float, y: float, th: float) -> Mat:
    c, s = math.cos(th), math.sin(th)  # se3(rot_z(th), [x, y, 0]), built in one go
    return np.array([[c, -s, 0.0, x], [s, c, 0.0, y], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def _inv(T: Mat) -> Mat:
    R, t = T[:3, :3], T[:3, 3]
    return se3(R.T, -R.T @ t)


# --- geometry helpers ---------------------------------------------------------------------
def _grow(f: Footprint, m: float) -> Footprint:
    if m == 0:
        return f
    if f.radius > 0:
        return Footprint(f.name, f.x, f.y, f.yaw, radius=f.radius + m)
    return Footprint(f.name, f.x, f.y, f.yaw, hx=f.hx + m, hy=f.hy + m)


def _overlap(a: Footprint, b: Footprint) -> bool:
    if (a.x - b.x) ** 2 + (a.y - b.y) ** 2 >= (a.bound + b.bound) ** 2:
        return False  # bounding circles apart
    if a.radius > 0 and b.radius > 0:
        return math.hypot(a.x - b.x, a.y - b.y) < a.radius + b.radius
    if a.radius > 0 or b.radius > 0:
        c, r = (a, b) if a.radius > 0 else (b, a)
        co, si = math.cos(r.yaw), math.sin(r.yaw)
        dx, dy = c.x - r.x, c.y - r.y
        lx, ly = co * dx + si * dy, -si * dx + co * dy
        qx = max(-r.hx, min(r.hx, lx))
        qy = max(-r.hy, min(r.hy, ly))
        return math.hypot(lx - qx, ly - qy) < c.radius

    # Two oriented rectangles: separating axis theorem on their four edge normals.
    def corners(f: Footprint) -> Mat:
        co, si = math.cos(f.yaw), math.sin(f.yaw)
        loc = np.array([[f.hx, f.hy], [-f.hx, f.hy], [-f.hx, -f.hy], [f.hx, -f.hy]])
        return loc @ np.array([[co, si], [-si, co]]) + [f.x, f.y]

    ca, cb = corners(a), corners(b)
    for f in (a, b):
        for ang in (f.yaw, f.yaw + math.pi / 2):
            ax = np.array([math.cos(ang), math.sin(ang)])
            pa, pb = ca @ ax, cb @ ax
            if pa.max() <= pb.min() or pb.max() <= pa.min():
                return False
    return True


@dataclass(frozen=True, eq=False)
class _Obb:
    """A box for occlusion rays: centre, yaw, half sizes."""

    name: str
    center: Mat
    yaw: float
    half: Mat

    def blocks(self, origin: Mat, targets: Mat) -> NDArray[np.bool_]:
        """Does the box cut the segments origin -> target (strictly between)?"""
        R = rot_z(self.yaw)
        o = R.T @ (origin - self.center)
        d = (targets - origin) @ R  # directions in the box frame
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-self.half - o) / d
            t2 = (self.half - o) / d
        lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
        par = np.abs(d) < 1e-12  # parallel to a slab: inside it always, outside never
        inside = np.abs(o) <= self.half
        lo = np.where(par, np.where(inside, -np.inf, np.inf), lo)
        hi = np.where(par, np.where(inside, np.inf, -np.inf), hi)
        tmin = lo.max(axis=1)
        tmax = hi.min(axis=1)
        return np.asarray((tmax >= tmin) & (tmax > 1e-6) & (tmin < 1.0 - 1e-4))


def _box_obb(b: BoxSpec, x: float | None = None, y: float | None = None,
             z0: float | None = None, yaw: float | None = None) -> _Obb:  # fmt: skip
    cx = b.center[0] if x is None else x
    cy = b.center[1] if y is None else y
    z = b.z0 if z0 is None else z0
    half = np.array(b.size) / 2
    return _Obb(b.name, np.array([cx, cy, z + half[2]]), b.yaw if yaw is None else yaw, half)


def _wall_box(w: Any) -> BoxSpec:
    (ax, ay), (bx, by) = w.start, w.end
    length = math.hypot(bx - ax, by - ay)
    yaw = math.atan2(by - ay, bx - ax)
    return BoxSpec(
        w.name, ((ax + bx) / 2, (ay + by) / 2), (length + w.thickness, w.thickness, w.height),
        yaw, 0.0, w.color,
    )  # fmt: skip


def _box_footprint(b: BoxSpec, x: float, y: float, yaw: float) -> Footprint:
    return Footprint(b.name, x, y, yaw, hx=b.size[0] / 2, hy=b.size[1] / 2)


@dataclass(frozen=True, eq=False)
class _Polyline:
    """A motion path with its arc lengths precomputed (evaluated every frame)."""

    points: Mat
    cum: tuple[float, ...]
    mode: str
    speed: float

    @staticmethod
    def of(path: Mat, speed: float, mode: str) -> _Polyline:
        pts = np.asarray(path, dtype=np.float64)
        if mode == "loop" and float(np.linalg.norm(pts[0] - pts[-1])) > 1e-9:
            pts = np.vstack([pts, pts[:1]])
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        cum = (0.0, *np.cumsum(seg).tolist())
        return _Polyline(pts, cum, mode, float(speed))

    def at(self, t: float) -> Mat:
        """Position after travelling speed * t (loop, pingpong, once)."""
        total = self.cum[-1]
        if total <= 0:
            return self.points[0].copy()
        s = self.speed * t
        if self.mode == "loop":
            s %= total
        elif self.mode == "pingpong":
            s %= 2 * total
            if s > total:
                s = 2 * total - s
        else:
            s = min(s, total)
        k = min(max(bisect.bisect_right(self.cum, s) - 1, 0), len(self.cum) - 2)
        seg = self.cum[k + 1] - self.cum[k]
        a = (s - self.cum[k]) / seg if seg > 0 else 0.0
        p0, p1 = self.points[k], self.points[k + 1]
        return np.asarray(p0 + a * (p1 - p0))


@dataclass(eq=False)
class _VisibilityJob:
    camera: SimCamera
    T_world_cam: Mat
    markers: list[tuple[int, float, str | None, Mat]]
    occluders: list[_Obb]
    result: list[VisibleMarker] | None = None

    def solve(self) -> list[VisibleMarker]:
        if self.result is not None:
            return self.result
        cam = self.camera
        T_cw = _inv(self.T_world_cam)
        origin = self.T_world_cam[:3, 3]
        w, h = cam.model.size
        out = []
        for mid, size, mount, T_wm in self.markers:
            T_cm = T_cw @ T_wm
            if float(T_cm[:3, 2] @ T_cm[:3, 3]) >= 0:
                continue  # seen from behind
            hs = size / 2
            obj = np.array([[-hs, hs, 0], [hs, hs, 0], [hs, -hs, 0], [-hs, -hs, 0], [0, 0, 0.0]])
            pc = obj @ T_cm[:3, :3].T + T_cm[:3, 3]
            if (pc[:, 2] <= 0.01).any():
                continue
            if not cam.distorted and not _pinhole_inside(cam.model.K, pc[:4], w, h):
                continue  # out of view: no need for the lens model
            px = cam.model.project(pc[:4])
            inside = (
                (px >= -0.5).all() and (px[:, 0] <= w - 0.5).all() and (px[:, 1] <= h - 0.5).all()
            )
            if not (np.isfinite(px).all() and inside):
                continue
            pw = obj @ T_wm[:3, :3].T + T_wm[:3, 3]
            skip = {mount, cam.robot}
            if any(o.blocks(origin, pw).any() for o in self.occluders if o.name not in skip):
                continue
            out.append(VisibleMarker(mid, px, T_cm))
        out.sort(key=lambda v: v.id)
        self.result = out
        return out


def _pinhole_inside(K: Mat, pc: Mat, w: int, h: int, margin: float = 1.0) -> bool:
    """Are all points (in front) inside the image of a lens without distortion, give or
    take ``margin`` pixels (the exact test with the camera model follows)?"""
    p = pc @ K.T
    u, v = p[:, 0] / p[:, 2], p[:, 1] / p[:, 2]
    return bool(u.min() >= -0.5 - margin and v.min() >= -0.5 - margin
                and u.max() <= w - 0.5 + margin and v.max() <= h - 0.5 + margin)  # fmt: skip


class _LazyVisible(Mapping[str, list[VisibleMarker]]):
    """Visibility per camera, solved only when looked at (ray tests cost ~0.3 ms a frame)."""

    def __init__(self, jobs: dict[str, _VisibilityJob | None]) -> None:
        self._jobs = jobs

    def __getitem__(self, key: str) -> list[VisibleMarker]:
        job = self._jobs[key]
        return [] if job is None else list(job.solve())

    def __iter__(self) -> Iterator[str]:
        return iter(self._jobs)

    def __len__(self) -> int:
        return len(self._jobs)


@dataclass(eq=False)
class _Drawn:
    """What the cameras draw at one instant: all robots (each camera leaves out its own)."""

    background: list[Polygon | Solid | Decal | Mesh]
    static_layers: int
    items: list[Solid | Decal | Placed]
    bodies: dict[str, Placed]


@dataclass(eq=False)
class _Snapshot:
    """The world at one instant, shared by every camera capturing then and the truth:
    poses and marker poses; the drawing, occluders and bounds are built when first asked
    (while nothing moved: snapshots are keyed by the world's state version)."""

    t: float
    poses: dict[str, tuple[float, float, float]]
    marker_T: dict[int, Mat]  # every marker, hidden or not
    markers: list[tuple[int, float, str | None, Mat]]  # (id, size, mount, T) not hidden
    drawn: _Drawn | None = None
    occluders: list[_Obb] | None = None
    bounds: tuple[float, float, float, float, float, float] | None = None


# --- the world ------------------------------------------------------------------------------
class World:
    """A running simulation of one ``Scene``. Deterministic given the scene and seed."""

    def __init__(
        self, scene: Scene, seed: int = 0, realtime: bool = False, sensing: Sensing | None = None,
        color: bool = True,
    ) -> None:  # fmt: skip
        """``sensing``: a profile applied to the scene (``sim.sensing.apply_profile``): the
        world is its true scene and ``belief`` what a behaviour is given; without it the
        scene is the truth and is believed exactly. ``color`` False: every camera delivers
        gray frames (``set_color`` per camera)."""
        if sensing is not None:
            scene = sensing.scene
        self.sensing = sensing or Sensing(scene, Belief.of(scene), "ideal", {})
        scene.check()
        if not scene.cameras:
            raise MarkerServoError(f"{scene.source}: cameras: a scene needs at least one camera")
        self.scene = scene
        self.seed = int(seed)
        self.realtime = realtime
        ss = np.random.SeedSequence(self.seed)
        kids = ss.spawn(1 + len(scene.cameras))
        self._rng = np.random.default_rng(kids[0])
        self.physics_dt = 1.0 / scene.physics_hz
        self._robots: dict[str, SimRobot] = {}
        for rs in scene.robots:
            model = robot_model(rs.type).with_limits(rs.limits)
            if rs.color is not None:
                from dataclasses import replace

                model = replace(model, body_color=rs.color)
            self._robots[rs.name] = SimRobot(rs.name, model, rs, rs.x, rs.y, rs.theta)
        self.controlled: str = scene.controlled or next(
            (r.name for r in scene.robots if r.path is None),
            scene.robots[0].name if scene.robots else "",
        )
        self.cameras: dict[str, SimCamera] = {}
        for cs, kid in zip(scene.cameras, kids[1:], strict=True):
            self.cameras[cs.name] = self._make_camera(cs, np.random.default_rng(kid))
            self.cameras[cs.name].color = color
        primary = scene.primary_camera
        if primary is None:
            onboard = [c.name for c in scene.cameras if c.robot == self.controlled]
            primary = onboard[0] if onboard else scene.cameras[0].name
        self.primary_camera = primary
        self.dt = 1.0 / self.cameras[primary].fps
        self._objects = {
            b.name: _Object(b, b.center[0], b.center[1], b.z0, b.yaw) for b in scene.objects
        }
        self._markers: dict[int, MarkerSpec] = {m.id: m for m in scene.markers}
        self._paths = {
            m.id: _Polyline.of(m.motion.path, m.motion.speed, m.motion.mode)
            for m in scene.markers
            if m.motion is not None
        }
        self._marker_override: dict[int, Mat] = {}
        self._solid_cache: dict[str, tuple[Any, Solid]] = {}
        self._bodies: dict[str, tuple[int, Solid]] = {}  # robot bodies in base_link
        # Snapshots by time, valid while nothing moved: the state version counts physics
        # ticks and runtime edits; edits also count alone (they change what is drawn).
        self._version = 0
        self._edits = 0
        self._tick_bodies: dict[str | int, Footprint] | None = None
        self._snaps: dict[tuple[float, int], _Snapshot] = {}
        self._hidden: set[int] = set()
        self._steps = 0
        self._tick = 0
        self.time = 0.0
        self._pending: list[tuple[float, str, float, Image, _VisibilityJob]] = []
        self._visible: dict[str, _VisibilityJob] = {}  # of the last frame delivered
        self._visible_stamp: dict[str, float] = {}
        self._wall_start: float | None = None  # realtime pacing starts at the first step
        self._build_static()

    # --- construction -------------------------------------------------------------------
    @classmethod
    def from_scene(
        cls,
        name_or_path: str | Path,
        seed: int = 0,
        realtime: bool = False,
        overrides: Mapping[str, Any] | None = None,
        profile: Profile | None = None,
        cameras: set[str] | None = None,
        color: bool = True,
    ) -> World:
        """A built-in scene by name (``list_scenes()``) or a YAML file, under a sensing
        ``profile`` (None: as written; see ``sim.sensing``; ``cameras``: the ones to
        calibrate, default all; ``color`` False: gray frames)."""
        scene = load_scene(name_or_path, overrides)
        sensing = None if profile is None else apply_profile(scene, profile, seed, cameras)
        return cls(scene, seed=seed, realtime=realtime, sensing=sensing, color=color)

    @property
    def belief(self) -> Belief:
        """What a behaviour is given: calibrations, mounts and marker sizes as believed."""
        return self.sensing.belief

    def _make_camera(self, cs: CameraSpec, rng: np.random.Generator) -> SimCamera:
        onboard = cs.robot is not None
        return SimCamera(
            cs.name, cs.model, cs.robot,
            cs.pose.copy() if onboard else None,
            None if onboard else cs.pose.copy(),
            cs.fps, cs.latency, cs.effects, rng,
        )  # fmt: skip

    def _build_static(self) -> None:
        sc = self.scene
        x0, y0, x1, y1 = sc.floor.extent
        floor_pts = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
        bg: list[Polygon | Solid | Decal] = []
        if sc.floor.texture is not None:
            T = flat_pose((x0 + x1) / 2, (y0 + y1) / 2, 0.0, 0.0)
            bg.append(TextureDecal(sc.floor.texture, x1 - x0, y1 - y0, T))
        else:
            bg.append(Polygon(floor_pts, sc.floor.color, np.array([0.0, 0.0, 1.0])))
        self._floor_layers = bg
        self._boundary: list[Solid] = []
        self._static_solids: list[Solid] = []
        self._static_obbs: list[_Obb] = []
        self._static_fp: list[Footprint] = []
        for w in sc.walls:
            b = _wall_box(w)
            solid = box_solid(b.name, b.center, b.size, b.yaw, 0.0, b.color)
            (self._boundary if w.boundary else self._static_solids).append(solid)
            self._static_obbs.append(_box_obb(b))
            self._static_fp.append(_box_footprint(b, b.center[0], b.center[1], b.yaw))
        for b in sc.obstacles:
            decals = self._decals_on(b.name, se3(rot_z(b.yaw), [b.center[0], b.center[1], b.z0]))
            self._static_solids.append(
                box_solid(b.name, b.center, b.size, b.yaw, b.z0, b.color, decals)
            )
            self._static_obbs.append(_box_obb(b))
            if b.collidable:
                self._static_fp.append(_box_footprint(b, b.center[0], b.center[1], b.yaw))
        # floor and room walls drawn in one pass (the same faces in the same order)
        self._static_bg = mesh_of([*self._floor_layers, *self._boundary])

    # --- accessors ----------------------------------------------------------------------
    def robot(self, name: str) -> SimRobot:
        if name not in self._robots:
            raise MarkerServoError(f"no robot named {name!r}; robots: {sorted(self._robots)}")
        return self._robots[name]

    @property
    def robots(self) -> dict[str, SimRobot]:
        return dict(self._robots)

    # --- runtime edits (tests, benchmarks) -------------------------------------------------
    def set_marker_pose(self, marker_id: int, T_world_marker: Mat) -> None:
        """Place a marker (it stops following its motion or mount)."""
        self._marker_spec(marker_id)
        self._marker_override[marker_id] = np.asarray(T_world_marker, dtype=np.float64).copy()
        self._edited()

    def set_marker_visible(self, marker_id: int, visible: bool) -> None:
        """Take a marker away (False) and bring it back (True)."""
        self._marker_spec(marker_id)
        if visible:
            self._hidden.discard(marker_id)
        else:
            self._hidden.add(marker_id)
        self._edited()

    def set_robot_pose(self, name: str, x: float, y: float, theta: float) -> None:
        """Teleport a robot (its odometry does not notice, as on a real robot)."""
        r = self.robot(name)
        r.x, r.y, r.theta = float(x), float(y), float(theta)
        r.v = r.vy = r.w = 0.0
        self._version += 1

    def set_color(self, camera: str, color: bool, every: int = 1) -> None:
        """BGR frames from ``camera`` (True), or gray ones (HxW: detection needs no more;
        a third of the drawing and noise; ``cvtColor`` of the BGR frame to within a level).
        ``every``: with ``color``, only the first capture and every ``every``-th after it
        in colour (a video that keeps every n-th frame), the others gray."""
        if camera not in self.cameras:
            raise MarkerServoError(f"no camera named {camera!r}; cameras: {sorted(self.cameras)}")
        if not (isinstance(every, int) and every >= 1):
            raise MarkerServoError(f"every must be an integer >= 1, got {every!r}")
        self.cameras[camera].color = bool(color)
        self.cameras[camera].color_every = every

    def _edited(self) -> None:
        self._edits += 1
        self._version += 1

    def _marker_spec(self, marker_id: int) -> MarkerSpec:
        if marker_id not in self._markers:
            raise MarkerServoError(
                f"no marker with id {marker_id} in the scene; ids: {sorted(self._markers)}"
            )
        return self._markers[marker_id]

    # --- poses at an instant ----------------------------------------------------------------
    def _robot_poses(self, t: float) -> dict[str, tuple[float, float, float]]:
        dt = t - self._tick * self.physics_dt
        return {n: r.pose_at(dt) for n, r in self._robots.items()}

    def _object_T(self, name: str, poses: Mapping[str, tuple[float, float, float]]) -> Mat:
        for r in self._robots.values():
            if r.holding == name and r.T_base_held is not None:
                return _T_world_base(*poses[r.name]) @ r.T_base_held
        return self._objects[name].T_world

    def _marker_T(
        self, m: MarkerSpec, t: float, poses: Mapping[str, tuple[float, float, float]]
    ) -> Mat:
        if m.id in self._marker_override:
            return self._marker_override[m.id]
        T = m.pose
        if m.motion is not None:
            T = T.copy()
            T[:3, 3] = self._paths[m.id].at(t)
            if m.motion.face is not None and m.mount is None:
                rx, ry, _th = poses[m.motion.face]
                n = T[:3, 2]
                turn = math.atan2(ry - T[1, 3], rx - T[0, 3]) - math.atan2(n[1], n[0])
                T[:3, :3] = rot_z(turn) @ T[:3, :3]
        if m.mount is None:
            return T
        if m.mount in self._robots:
            return _T_world_base(*poses[m.mount]) @ T
        return self._object_T(m.mount, poses) @ T

    def marker_poses(self, t: float | None = None) -> dict[int, Mat]:
        t = self.time if t is None else t
        poses = self._robot_poses(t)
        return {i: self._marker_T(m, t, poses) for i, m in self._markers.items()}

    def _decal(self, m: MarkerSpec, T: Mat) -> MarkerDecal:
        return MarkerDecal(m.id, m.dictionary, m.size, T, m.quiet_cells)

    def _decals_on(self, mount: str, T_world_mount: Mat) -> list[Decal]:
        out: list[Decal] = []
        for m in self._markers.values():
            if m.mount == mount and m.id not in self._hidden and m.id not in self._marker_override:
                out.append(self._decal(m, T_world_mount @ m.pose))
        return out

    # --- geometry -------------------------------------------------------------------------
    def geometry(self, t: float | None = None, exclude_robot: str | None = None) -> SceneGeometry:
        """Everything visible at time ``t`` (default now); ``exclude_robot``: the body of
        the robot a camera sits on is left out (a camera does not see itself)."""
        return self._scene_geometry(self._snapshot(self.time if t is None else t),
                                    exclude_robot, True)  # fmt: skip

    def _scene_geometry(
        self, snap: _Snapshot, exclude_robot: str | None, with_bounds: bool
    ) -> SceneGeometry:
        drawn = self._drawn(snap)
        own = drawn.bodies.get(exclude_robot) if exclude_robot is not None else None
        items = drawn.items if own is None else [it for it in drawn.items if it is not own]
        # the drawing of floor and walls is kept for a fixed camera only (onboard, every
        # frame has a new pose)
        static = drawn.static_layers if exclude_robot is None else 0
        bounds = None
        if with_bounds:  # only a lens with distortion uses them (its view's ray angle)
            if snap.bounds is None:
                snap.bounds = self._bounds(snap)
            bounds = snap.bounds
        return SceneGeometry(self.scene.background_color, drawn.background, items, bounds,
                             static)  # fmt: skip

    def _snapshot(self, t: float) -> _Snapshot:
        """The world at ``t``, built once for all the cameras (and the truth) that look at
        it then; what is drawn and the occluders are built when first asked."""
        key = (t, self._version)
        snap = self._snaps.get(key)
        if snap is not None:
            return snap
        if len(self._snaps) >= 16:
            self._snaps.clear()
        poses = self._robot_poses(t)
        marker_T = {i: self._marker_T(m, t, poses) for i, m in self._markers.items()}
        visible = [(m.id, m.size, m.mount, marker_T[m.id]) for m in self._markers.values()
                   if m.id not in self._hidden]  # fmt: skip
        snap = _Snapshot(t, poses, marker_T, visible)
        self._snaps[key] = snap
        return snap

    def _drawn(self, snap: _Snapshot) -> _Drawn:
        """What the cameras draw at the snapshot's instant (every robot; each camera
        leaves out its own)."""
        if snap.drawn is not None:
            return snap.drawn
        poses, marker_T = snap.poses, snap.marker_T
        bg = list(self._static_bg)
        items: list[Solid | Decal | Placed] = list(self._static_solids)
        bodies: dict[str, Placed] = {}
        for r in self._robots.values():
            placed = Placed(self._body(r), _T_world_base(*poses[r.name]), tint=r.model.body_color)
            bodies[r.name] = placed
            items.append(placed)
        for name, ob in self._objects.items():
            T = self._object_T(name, poses)
            key_o = (T.tobytes(), self._edits)
            cached = self._solid_cache.get(name)
            if cached is None or cached[0] != key_o:  # objects mostly stand still: reuse
                yaw = math.atan2(T[1, 0], T[0, 0])
                solid = box_solid(name, (float(T[0, 3]), float(T[1, 3])), ob.spec.size, yaw,
                                  float(T[2, 3]), ob.spec.color, self._decals_on(name, T))  # fmt: skip
                cached = (key_o, solid)
                self._solid_cache[name] = cached
            items.append(cached[1])
        for mk in self._markers.values():
            if mk.id in self._hidden:
                continue
            if mk.mount is not None and mk.id not in self._marker_override:
                continue
            T = marker_T[mk.id]
            d = self._decal(mk, T)
            if T[2, 2] > 0.99 and T[2, 3] < 0.01:
                bg.append(d)  # lying on the floor: under everything standing on it
            else:
                items.append(d)
        snap.drawn = _Drawn(bg, len(self._static_bg), items, bodies)
        return snap.drawn

    def _occluders_at(self, snap: _Snapshot) -> list[_Obb]:
        if snap.occluders is None:
            snap.occluders = self._occluders(snap.t, snap.poses)
        return snap.occluders

    def _body(self, r: SimRobot) -> Solid:
        """A robot's body in its base_link with the markers mounted on it (rebuilt only
        when markers are edited)."""
        hit = self._bodies.get(r.name)
        if hit is not None and hit[0] == self._edits:
            return hit[1]
        m = r.model
        decals = self._decals_on(r.name, np.eye(4))
        c = (m.body_offset, 0.0)
        if m.body_shape == "prism":
            solid = prism_solid(r.name, c, max(m.body_size[:2]) / 2, m.body_size[2], m.body_color,
                                8, 0.0, 0.0, decals)  # fmt: skip
        else:
            solid = box_solid(r.name, c, m.body_size, 0.0, 0.0, m.body_color, decals)
        self._bodies[r.name] = (self._edits, solid)
        return solid

    def _bounds(self, snap: _Snapshot) -> tuple[float, float, float, float, float, float]:
        """A box holding the whole world: the floor, walls, bodies and markers."""
        x0, y0, x1, y1 = self.scene.floor.extent
        z1 = 0.6
        for w in self.scene.walls:
            z1 = max(z1, w.height)
        for b in [*self.scene.obstacles, *self.scene.objects]:
            z1 = max(z1, b.z0 + b.size[2] + 0.3)
        pts = [p[:2] for p in snap.poses.values()]
        for m in self._markers.values():
            T = snap.marker_T[m.id]
            pts.append((float(T[0, 3]), float(T[1, 3])))
            z1 = max(z1, float(T[2, 3]) + m.size)
        for px, py in pts:  # anything off the floor (0.4 m margin for bodies)
            x0, x1 = min(x0, px - 0.4), max(x1, px + 0.4)
            y0, y1 = min(y0, py - 0.4), max(y1, py + 0.4)
        return (x0, y0, -0.01, x1, y1, z1)

    def _occluders(self, t: float, poses: Mapping[str, tuple[float, float, float]]) -> list[_Obb]:
        obbs = list(self._static_obbs)
        for r in self._robots.values():
            x, y, th = poses[r.name]
            m = r.model
            c = np.array([x + m.body_offset * math.cos(th), y + m.body_offset * math.sin(th),
                          m.body_size[2] / 2])  # fmt: skip
            obbs.append(_Obb(r.name, c, th, np.array(m.body_size) / 2))
        for name, ob in self._objects.items():
            T = self._object_T(name, poses)
            yaw = math.atan2(T[1, 0], T[0, 0])
            obbs.append(_box_obb(ob.spec, float(T[0, 3]), float(T[1, 3]), float(T[2, 3]), yaw))
        return obbs

    def camera_pose(self, name: str, t: float | None = None) -> Mat:
        """T_world_cam of a camera at time ``t`` (default now)."""
        cam = self.cameras[name]
        if cam.T_world_cam is not None:
            return cam.T_world_cam
        assert cam.robot is not None and cam.T_base_cam is not None
        x, y, th = self._snapshot(self.time if t is None else t).poses[cam.robot]
        return _T_world_base(x, y, th) @ cam.T_base_cam

    def visible_markers(self, name: str, t: float | None = None) -> list[VisibleMarker]:
        """Markers fully in view of a camera at ``t``: in front, facing it, all four corners
        inside the image, and no corner or the centre hidden behind a body."""
        return self._visibility_job(name, self.time if t is None else t).solve()

    def _visibility_job(self, name: str, t: float) -> _VisibilityJob:
        """Everything visibility needs at ``t``, kept so that it is solved only if asked."""
        snap = self._snapshot(t)
        return _VisibilityJob(self.cameras[name], self.camera_pose(name, t), snap.markers,
                              self._occluders_at(snap))  # fmt: skip

    # --- rendering -------------------------------------------------------------------------
    def render_camera(
        self, name: str, t: float | None = None, effects: bool = True, color: bool | None = None
    ) -> Image:
        """The frame camera ``name`` captures at time ``t`` (default now), with its effects
        (motion blur averages renders over the exposure) drawn from its own rng; ``color``:
        BGR or gray (default: the camera's ``set_color``)."""
        t = self.time if t is None else t
        cam = self.cameras[name]
        color = cam.color if color is None else color
        fx = cam.effects
        n = fx.blur_samples if (effects and fx.exposure > 0) else 1
        if n == 1:
            img = self._render_at(cam, t, color)
        else:
            w, h = cam.model.size
            acc = np.zeros((h, w, 3) if color else (h, w), np.float32)
            for j in range(n):
                tj = t - fx.exposure * (1.0 - j / (n - 1))
                cv2.accumulate(self._render_at(cam, tj, color), acc)
            # the mean, rounded half up, in place (0.5 <= acc / n + 0.5 <= 255.5: no clip)
            np.divide(acc, n, out=acc)
            acc += 0.5
            img = acc.astype(np.uint8)
        return apply_effects(img, fx.at(t), cam.rng) if effects else img

    def _render_at(self, cam: SimCamera, t: float, color: bool) -> Image:
        geo = self._scene_geometry(self._snapshot(t), cam.robot, cam.distorted)
        return render_clean(cam.model, self.camera_pose(cam.name, t), geo, gray=not color)

    def top_view(self, size: int = 800) -> Image:
        """A near-orthographic view from above with robot names and headings (for authors)."""
        x0, y0, x1, y1 = self.scene.floor.extent
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        span = max(x1 - x0, y1 - y0)
        height = 40.0 * span
        f = size / 2 / (span / 2 / height)
        K = np.array([[f, 0, (size - 1) / 2], [0, f, (size - 1) / 2], [0, 0, 1.0]])
        cam = _top_camera(K, size)
        T = look_at(np.array([cx, cy, height]), np.array([cx, cy, 0.0]), 0.0)
        img = render_clean(cam, T, self.geometry())
        T_cw = _inv(T)
        for r in self._robots.values():
            p = np.array([[r.x, r.y, 0.3], [r.x + 0.2 * math.cos(r.theta),
                          r.y + 0.2 * math.sin(r.theta), 0.3]])  # fmt: skip
            uv = cam.project(p @ T_cw[:3, :3].T + T_cw[:3, 3])
            a, b = (round(v) for v in uv[0]), (round(v) for v in uv[1])
            pa, pb = tuple(a), tuple(b)
            cv2.arrowedLine(img, pa, pb, (0, 220, 255), 2, cv2.LINE_AA, tipLength=0.3)
            cv2.putText(img, r.name, (pa[0] + 6, pa[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                        (0, 220, 255), 1, cv2.LINE_AA)  # fmt: skip
        for mid, T in self.marker_poses().items():
            if mid in self._hidden:
                continue
            uv = cam.project((T[:3, 3] + [0, 0, 0.3]) @ T_cw[:3, :3].T + T_cw[:3, 3])[0]
            q = (round(uv[0]) + 8, round(uv[1]) - 8)
            cv2.putText(img, f"#{mid}", q, cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 0, 255), 1,
                        cv2.LINE_AA)  # fmt: skip
        for c in self.cameras.values():
            if c.T_world_cam is None:
                continue
            uv = cam.project((c.T_world_cam[:3, 3] * [1, 1, 0] + [0, 0, 0.3]) @ T_cw[:3, :3].T
                             + T_cw[:3, 3])[0]  # fmt: skip
            q = (round(uv[0]), round(uv[1]))
            cv2.drawMarker(img, q, (255, 200, 0), cv2.MARKER_TILTED_CROSS, 14, 2)
            cv2.putText(img, c.name, (q[0] + 8, q[1] + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                        (255, 200, 0), 1, cv2.LINE_AA)  # fmt: skip
        return img

    # --- stepping ---------------------------------------------------------------------------
    def step(self, command: Command | None = None) -> SimObservation:
        """Apply ``command`` to the controlled robot for one control period and return the
        frames delivered during it, the odometry at its end and the contacts it had.

        ``None`` keeps the last command (as a latched cmd_vel); a watchdog belongs to the
        limits layer. Odometry starts at (0, 0, 0) where the robot starts (REP-105 odom).
        Every frame is a new array the world never touches again (the run video draws
        it later, on another thread).
        """
        self._version += 1  # a gripper may let go below, and time moves on
        ctrl = self._robots.get(self.controlled)
        if ctrl is not None and command is not None:
            ctrl.target = ctrl.model.saturate(command)
            if command.gripper is not None and ctrl.model.gripper:
                self._gripper(ctrl, command.gripper)
        t0 = self.time
        self._steps += 1
        t_end = self._steps * self.dt
        captures: list[tuple[float, str, bool]] = []
        for cam in self.cameras.values():
            while True:
                tc = cam.next_index / cam.fps
                if tc > t_end + _EPS:
                    break
                captures.append((tc, cam.name, cam.color_of(cam.next_index)))
                cam.next_index += 1
        captures.sort()
        contacts: list[str] = []
        for tc, name, color in captures:
            self._advance(tc, contacts)
            img = self.render_camera(name, tc, color=color)
            vis = self._visibility_job(name, tc)
            cam = self.cameras[name]
            self._pending.append((tc + cam.latency, name, tc, img, vis))
        self._advance(t_end, contacts)
        self.time = t_end
        images: dict[str, Image] = {}
        stamps: dict[str, float] = {}
        keep = []
        for item in sorted(self._pending, key=lambda p: p[0]):
            due, name, tc, img, vis = item
            if due <= t_end + _EPS:
                images[name] = img
                stamps[name] = tc
                self._visible[name] = vis
                self._visible_stamp[name] = tc
            else:
                keep.append(item)
        self._pending = keep
        if self.realtime:
            if self._wall_start is None:
                self._wall_start = _time.monotonic() - t0
            lag = self._wall_start + t_end - _time.monotonic()
            if lag > 0:
                _time.sleep(lag)
        return SimObservation(
            time=t_end,
            images=images,
            odometry=self._odometry(ctrl, t_end),
            stamps=stamps,
            collisions=list(dict.fromkeys(contacts)),
            gripper_holding=None if ctrl is None else ctrl.holding,
        )

    def _odometry(self, r: SimRobot | None, t: float) -> Odometry:
        if r is None:
            return Odometry(stamp=t)
        v, vy, w = r.odom_vel
        return Odometry(r.odom[0], r.odom[1], r.odom[2], v, vy, w, t)

    def _advance(self, t: float, contacts: list[str]) -> None:
        h = self.physics_dt
        while (self._tick + 1) * h <= t + _EPS:
            self._physics_tick(h, contacts)
            self._tick += 1

    def _gripper(self, r: SimRobot, action: str) -> None:
        if action == "close" and not r.gripper_closed and r.gripper_goal != "close":
            r.gripper_goal, r.gripper_timer = "close", r.model.gripper_time
        elif action == "open" and (r.gripper_closed or r.gripper_goal == "close"):
            r.gripper_goal, r.gripper_timer = "open", r.model.gripper_time
            if r.holding is not None:
                self._release(r)  # the jaws let go at once
        elif action not in ("open", "close"):
            raise MarkerServoError(f"gripper action must be 'open' or 'close', got {action!r}")

    def _release(self, r: SimRobot) -> None:
        """Put the held object down where it is, on the highest surface under its centre."""
        assert r.holding is not None and r.T_base_held is not None
        ob = self._objects[r.holding]
        T = _T_world_base(r.x, r.y, r.theta) @ r.T_base_held
        ob.x, ob.y, ob.yaw = float(T[0, 3]), float(T[1, 3]), math.atan2(T[1, 0], T[0, 0])
        r.holding, r.T_base_held = None, None
        self._tick_bodies = None
        z = 0.0
        supports = [(b, b.center[0], b.center[1], b.yaw) for b in self.scene.obstacles]
        supports += [(o.spec, o.x, o.y, o.yaw) for n, o in self._objects.items() if o is not ob]
        for b, bx, by, byaw in supports:
            top = b.z0 + b.size[2]
            inside = _overlap(
                Footprint("", ob.x, ob.y, radius=1e-6), _box_footprint(b, bx, by, byaw)
            )
            if inside and top <= float(T[2, 3]) + 1e-6:
                z = max(z, top)
        ob.z0 = z

    def _grasp(self, r: SimRobot) -> None:
        m = r.model
        T_wb = _T_world_base(r.x, r.y, r.theta)
        T_bw = _inv(T_wb)
        taken = {o.holding for o in self._robots.values()}
        best: tuple[float, str] | None = None
        for name, ob in self._objects.items():
            if name in taken:
                continue
            c = T_bw @ np.array([ob.x, ob.y, ob.z0 + ob.spec.size[2] / 2, 1.0])
            if m.jaw_x[0] <= c[0] <= m.jaw_x[1] and abs(c[1]) <= m.jaw_half_width \
                    and m.jaw_z[0] <= c[2] <= m.jaw_z[1]:  # fmt: skip
                d = abs(c[1]) + abs(c[0] - sum(m.jaw_x) / 2)
                if best is None or d < best[0]:
                    best = (d, name)
        if best is not None:
            self._tick_bodies = None  # a held object is no obstacle
            ob = self._objects[best[1]]
            r.holding = best[1]
            r.T_base_held = T_bw @ ob.T_world

    def _physics_tick(self, h: float, contacts: list[str]) -> None:
        self._version += 1
        self._tick_bodies = None
        for r in self._robots.values():
            if r.spec.path is not None:
                r.target = self._follow_path(r)
            m = r.model
            tv, tvy, tw = r.target
            r.v = rate_limit(r.v, tv, m.a_max, h)
            r.vy = rate_limit(r.vy, tvy, m.ay_max, h) if m.holonomic else 0.0
            r.w = rate_limit(r.w, tw, m.alpha_max, h)
            if r.v != 0.0 or r.vy != 0.0 or r.w != 0.0:  # standing still: nothing moves
                self._move(r, h, contacts)
            else:
                r.odom_vel = (0.0, 0.0, 0.0)
            if r.gripper_goal is not None:
                r.gripper_timer -= h
                if r.gripper_timer <= 0:
                    r.gripper_closed = r.gripper_goal == "close"
                    if r.gripper_closed:
                        self._grasp(r)
                    r.gripper_goal = None

    def _move(self, r: SimRobot, h: float, contacts: list[str]) -> None:
        v, vy, w = r.v, r.vy, r.w
        # Wheel slip: the ground moves the robot a little differently from the wheels.
        if r.spec.slip_noise > 0:
            k = self._rng.normal(1.0, r.spec.slip_noise, 3)
            v, vy, w = v * k[0], vy * k[1], w * k[2]
        nx, ny, nth = integrate(r.x, r.y, r.theta, v, vy, w, h)
        hit = self._hits(r, nx, ny, nth)
        if hit:
            r.v = r.vy = r.w = 0.0  # stopped at contact
            new = frozenset(hit)
            if new - r.contacts:
                r.collision_count += 1
            r.contacts = new
            if r.name == self.controlled:
                contacts.extend(hit)
        else:
            r.x, r.y, r.theta = nx, ny, nth
            r.contacts = frozenset()
            if self._tick_bodies is not None:
                self._tick_bodies[r.name] = r.footprint()
        # Odometry integrates the wheel speeds (not the slip), with drift noise and the
        # systematic error of wheel radii and track width the firmware assumes (UMBmark).
        ov, ovy, ow = (0.0, 0.0, 0.0) if hit else (r.v, r.vy, r.w)
        bv, bvy, bw = r.spec.odom_scale
        ov, ovy, ow = ov * bv, ovy * bvy, ow * bw
        if r.spec.odom_noise > 0 and not hit:
            k = self._rng.normal(0.0, r.spec.odom_noise, 3)
            ov, ovy, ow = ov * (1 + k[0]), ovy * (1 + k[1]), ow + k[2] * max(abs(ov), abs(ow))
        r.odom[0], r.odom[1], r.odom[2] = integrate(r.odom[0], r.odom[1], r.odom[2], ov, ovy, ow, h)
        r.odom_vel = (ov, ovy, ow)

    def _hits(self, r: SimRobot, x: float, y: float, th: float) -> list[str]:
        """Bodies the move to (x, y, th) would newly touch (a robot placed inside one may
        still drive out of it)."""
        bodies = self._bodies_now()
        new, now = r.footprint(x, y, th), bodies[r.name]
        nx, ny, nb = new.x, new.y, new.bound
        out = []
        for n, b in bodies.items():
            dx, dy, rr = b.x - nx, b.y - ny, b.bound + nb
            # most bodies are far: their bounding circles are compared here, not in a call
            if dx * dx + dy * dy < rr * rr and n != r.name and _overlap(new, b) \
                    and not _overlap(now, b):  # fmt: skip
                out.append(b.name)
        return out

    def _bodies_now(self) -> dict[str | int, Footprint]:
        """Footprints of walls, obstacles, free objects, then robots (by name), kept for a
        physics tick: each robot's is replaced as it moves (built once, not per robot)."""
        if self._tick_bodies is None:
            bodies: dict[str | int, Footprint] = dict(enumerate(self._static_fp))
            held = {o.holding for o in self._robots.values()}
            for name, ob in self._objects.items():
                if name not in held and ob.spec.collidable:
                    bodies[len(bodies)] = _box_footprint(ob.spec, ob.x, ob.y, ob.yaw)
            for o in self._robots.values():
                bodies[o.name] = o.footprint()
            self._tick_bodies = bodies
        return self._tick_bodies

    def _follow_path(self, r: SimRobot) -> tuple[float, float, float]:
        """Scripted robots: turn towards the next waypoint, drive when roughly facing it."""
        path = r.spec.path
        assert path is not None
        if r.path_done:
            return (0.0, 0.0, 0.0)
        goal = path[r.path_index]
        dx, dy = goal[0] - r.x, goal[1] - r.y
        if math.hypot(dx, dy) < 0.03:
            n = len(path)
            mode = r.spec.path_mode
            if mode == "loop":
                r.path_index = (r.path_index + 1) % n
            elif mode == "pingpong":
                if not 0 <= r.path_index + r.path_dir < n:
                    r.path_dir = -r.path_dir
                r.path_index += r.path_dir
            elif r.path_index + 1 < n:
                r.path_index += 1
            else:
                r.path_done = True
                return (0.0, 0.0, 0.0)
            goal = path[r.path_index]
            dx, dy = goal[0] - r.x, goal[1] - r.y
        err = math.atan2(dy, dx) - r.theta
        err = math.atan2(math.sin(err), math.cos(err))
        v = min(r.spec.path_speed, r.model.v_max) * max(0.0, math.cos(err)) ** 3
        return r.model.saturate(Command(v, 0.0, 3.0 * err))

    # --- truth ------------------------------------------------------------------------------
    def truth(self) -> Truth:
        """Ground truth now (evaluation only)."""
        snap = self._snapshot(self.time)
        poses = snap.poses
        robots = {}
        for n, r in self._robots.items():
            x, y, th = poses[n]
            robots[n] = RobotState(x, y, th, r.v, r.vy, r.w)
        objects = {n: self._object_T(n, poses) for n in self._objects}
        fps = {n: r.footprint(*poses[n]) for n, r in self._robots.items()}
        static = [*self._static_fp]
        held = {o.holding for o in self._robots.values()}
        for n, ob in self._objects.items():
            if n not in held:
                static.append(_box_footprint(ob.spec, ob.x, ob.y, ob.yaw))
        return Truth(
            time=self.time,
            robots=robots,
            marker_poses={i: T for i, T in snap.marker_T.items() if i not in self._hidden},
            visible=_LazyVisible({k: self._visible.get(k) for k in self.cameras}),
            visible_stamps=dict(self._visible_stamp),
            held={n: r.holding for n, r in self._robots.items() if r.model.gripper},
            collisions={n: r.collision_count for n, r in self._robots.items()},
            object_poses=objects,
            footprints=fps,
            static=tuple(static),
        )


_TOP_CAMS: dict[tuple[int, float], CameraModel] = {}


def _top_camera(K: Mat, size: int) -> CameraModel:
    key = (size, float(K[0, 0]))
    cam = _TOP_CAMS.get(key)
    if cam is None:
        cam = CameraModel(K, np.zeros(5), size, size, name="top")
        _TOP_CAMS[key] = cam
    return cam
