"""Scenes: dataclasses you can build in code, and their YAML form with validation.

Every error names the file and the field (``chase.yaml: markers[0].id: ...``). At the user's
edge angles are in degrees (``*_deg``) and colours are RGB lists or names; inside, radians
and BGR. Lengths in metres, world frame z up (REP-103). The YAML schema::

    name: my_scene                       # optional; physics_hz: 100; background: [r, g, b]
    floor: {color: [r, g, b] | name, texture: img.png, extent: [x0, y0, x1, y1]}
    room: {size: [sx, sy], center: [x, y], wall_height: 0.5, wall_color: ...}
    walls:     {NAME: {from: [x, y], to: [x, y], height, thickness, color}}
    obstacles: {NAME: {center: [x, y], size: [sx, sy, sz], z: 0, yaw_deg, color, collidable}}
    objects:   {NAME: {center, size, z, yaw_deg, color,          # graspable boxes
                       markers: [{id, size, face: -x|+x|-y|+y|top, offset: [du, dv]}]}}
    robots:    {NAME: {type: turtlebot3_burger | robomaster_ep | thymio,
                       pose: [x, y, theta_deg], controlled: true,
                       path: [[x, y], ...], path_speed: 0.1, path_mode: loop|pingpong|once,
                       noise: {slip: 0.0, odom_drift: 0.0, odom_scale: [1, 1, 1]},
                       limits: {v_max: ...}, color}}
    markers:   - {id, size (black square edge), dictionary: DICT_5X5_250, quiet_cells: 1,
                  one of  pose: {xyz: [x, y, z], rpy_deg: [r, p, y]}
                          upright: {x, y, z (centre), facing_deg}   # face looks along facing
                          flat: {x, y, z, heading_deg}              # face up, x along heading
                  or mount: {robot: NAME | object: NAME, <one of the above, in its frame>},
                     (mount: {robot: NAME} alone: the robot type's marker mount,
                      markerservo.robots),
                  motion: {path: [[x, y(, z)], ...], speed, mode: pingpong|loop|once,
                           face: ROBOT}}   # optional: keep the face turned to a robot
    cameras:   {NAME: {robot: NAME, mount: {x, y, z, pitch_deg, yaw_deg}     # onboard
                       (no mount: the robot type's camera mount, markerservo.robots)
                       | position: [x, y, z], look_at: [x, y, z], roll_deg,  # fixed
                       intrinsics: {width, height, hfov_deg | K: [fx, fy, cx, cy] or 3x3,
                                    dist: [...], model: plumb_bob|fisheye | file: calib.yaml},
                       fps: 30, latency: 0.0,
                       effects: {noise_sigma, brightness, contrast, gamma, exposure,
                                 blur_samples, jpeg_quality,
                                 lighting_swing, lighting_period}}}   # brightness +- swing
    controlled: NAME          # the robot World.step drives (default: first non-scripted)
    primary_camera: NAME      # sets World.dt (default: first camera on the controlled robot)

Names (of walls, obstacles, objects, robots, cameras) are 1-64 letters, digits, ``_`` or
``-``: they become file names and ROS topics. Bounds (so that no file asks for unbounded
work or memory; each far above what a lab scene needs): physics_hz 10..1000, fps 1..240,
latency <= 1 s, images up to 4096 x 2160 pixels (sides <= 4096), at most 8 cameras
rendering together at most 4096 x 2160 x 30 pixels per simulated second, 16 robots, 256
walls + obstacles + objects, 128 markers; any number within +-10000 (a focal length
1e7); files <= 1 MB, no YAML aliases.

A file is simulated as written. The realistic sensing profile (``sim.sensing``, the default
for the built-in scenes) perturbs a copy of it: latency, exposure, noise, JPEG, lighting,
the mount, marker sizes and odometry, each figure with its source in docs/sensing.md.
"""

from __future__ import annotations

import copy
import math
import re
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError, SceneError
from markerservo.markers import canonical_dictionary_name, dictionary_size
from markerservo.pose import forward_camera, rot_x, rot_y, rot_z, se3
from markerservo.robots import ROBOTS
from markerservo.robots import RobotSpec as RobotTypeSpec
from markerservo.sim.render import Effects
from markerservo.sim.robots import LIMIT_NAMES, ROBOT_MODELS
from markerservo.yamlsafe import AliasError, load_no_aliases

Mat = NDArray[np.float64]
BGR = tuple[int, int, int]
PathMode = Literal["loop", "pingpong", "once"]

SCENES_DIR = Path(__file__).resolve().parent / "scenes"

# Bounds that keep a scene file from asking for unbounded work or memory, each well above
# what a lab scene needs (the built-in ones: 2-3 kB, 1-2 cameras of 640x480 at 15-30 fps).
# A hand-written scene is a few kB, a generated one with long paths a few hundred; libyaml
# reads a megabyte in about a second.
MAX_SCENE_BYTES = 1024 * 1024
MAX_ABS = 1e4  # any number (metres, degrees, pixels, Hz) except a focal length
MAX_FOCAL = 1e7  # pixels (K)
MAX_TEXT = 1000  # characters of a name or description
MIN_PHYSICS_HZ = 10.0
MAX_PHYSICS_HZ = 1000.0  # the kinematics are exact per tick: 100 Hz is plenty
MIN_FPS = 1.0  # one control step is one frame of the primary camera
MAX_FPS = 240.0  # the fastest common USB cameras
MAX_LATENCY = 1.0  # s; real cameras: 30-150 ms (docs/sensing.md)
MAX_IMAGE_SIDE = 4096  # pixels, width and height
MAX_IMAGE_PIXELS = 4096 * 2160  # 4K: rendering and detection cost grow with the area
MAX_CAMERAS = 8
# Pixels rendered per simulated second, over all cameras (motion blur renders each frame
# blur_samples times): 4K at 30 fps. A world renders roughly 100 Mpx/s on one core.
MAX_PIXEL_RATE = 4096 * 2160 * 30
MAX_IN_FLIGHT_BYTES = 512 * 1024 * 1024  # frames rendered, not yet delivered (latency)
MAX_BLUR_SAMPLES = 64
MAX_EXPOSURE = 1.0  # s
MAX_ROBOTS = 16  # each moving robot tests every body on every physics tick
MAX_BODIES = 256  # walls (room walls included), obstacles and objects
# Markers, objects' included: every frame draws each one, and the report plots each (a
# lab scene has a handful; a 10 x 10 marker field fits).
MAX_MARKERS = 128
MAX_MARKER_SIZE = 10.0  # m
MAX_QUIET_CELLS = 10.0
MAX_SPEED = 100.0  # m/s, rad/s, m/s^2: robot limits, path and marker speeds
# Names of walls, obstacles, objects, robots and cameras: they become file names
# (``sim render`` writes <camera>.png) and ROS topics, so no paths, spaces or controls.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_-]{0,63}")

COLORS: dict[str, BGR] = {  # names people write -> BGR
    "white": (255, 255, 255),
    "black": (0, 0, 0),
    "gray": (128, 128, 128),
    "grey": (128, 128, 128),
    "lightgray": (200, 200, 200),
    "darkgray": (70, 70, 70),
    "red": (30, 30, 210),
    "green": (40, 170, 40),
    "blue": (200, 80, 30),
    "yellow": (40, 210, 230),
    "orange": (30, 130, 240),
    "brown": (40, 80, 130),
    "wood": (100, 150, 190),
    "beige": (190, 215, 230),
}


# --- the scene, as code -------------------------------------------------------------
@dataclass
class MarkerMotion:
    """Move along a polyline (Nx3 world points, or relative to the mount) at ``speed`` m/s.

    ``face``: a robot's name: the marker turns about the vertical to keep its face towards
    that robot, as a person carrying a marker sheet does.
    """

    path: Mat
    speed: float
    mode: PathMode = "pingpong"
    face: str | None = None


@dataclass
class MarkerSpec:
    """A marker. ``pose`` is T_world_marker, or T_mount_marker when ``mount`` names a robot
    or an object (the marker then moves with it). ``size``: black square edge (m)."""

    id: int
    size: float
    pose: Mat
    dictionary: str = "DICT_5X5_250"
    mount: str | None = None
    motion: MarkerMotion | None = None
    quiet_cells: float = 1.0


@dataclass
class BoxSpec:
    """An upright cuboid: footprint centre (x, y), size (sx, sy, sz), bottom at ``z0``."""

    name: str
    center: tuple[float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0
    z0: float = 0.0
    color: BGR = (30, 30, 210)
    collidable: bool = True


@dataclass
class WallSpec:
    name: str
    start: tuple[float, float]
    end: tuple[float, float]
    height: float = 0.5
    thickness: float = 0.05
    color: BGR = (200, 205, 210)
    boundary: bool = False  # a room wall: drawn behind everything inside the room


@dataclass
class FloorSpec:
    """Floor plane z = 0 over ``extent`` (x0, y0, x1, y1): a flat colour, or a texture image
    (BGR) stretched once over the whole extent (its top edge at y1, its left edge at x0)."""

    color: BGR = (150, 160, 165)
    extent: tuple[float, float, float, float] = (-5.0, -5.0, 5.0, 5.0)
    texture: NDArray[np.uint8] | None = None


@dataclass
class RobotSpec:
    """A robot of a known ``type`` at (x, y, theta). ``path``: scripted waypoints (Nx2)."""

    name: str
    type: str
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    path: Mat | None = None
    path_speed: float = 0.1
    path_mode: PathMode = "loop"
    slip_noise: float = 0.0  # relative std of executed vs commanded wheel speed
    odom_noise: float = 0.0  # relative std of odometry vs executed speed (drift)
    # odometry / executed speed (vx, vy, wz): wheel radii and track width off (1 = exact)
    odom_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    limits: dict[str, float] = field(default_factory=dict)
    color: BGR | None = None


@dataclass
class CameraSpec:
    """An onboard camera (``robot`` set, ``pose`` = T_base_cam) or a fixed one (``robot``
    None, ``pose`` = T_world_cam). Optical frame: z forward, x right, y down."""

    name: str
    model: CameraModel
    pose: Mat
    robot: str | None = None
    fps: float = 30.0
    latency: float = 0.0
    effects: Effects = field(default_factory=Effects)


@dataclass
class Scene:
    """A whole world. Build it in code or load it with ``load_scene``."""

    name: str = "scene"
    floor: FloorSpec = field(default_factory=FloorSpec)
    walls: list[WallSpec] = field(default_factory=list)
    markers: list[MarkerSpec] = field(default_factory=list)
    obstacles: list[BoxSpec] = field(default_factory=list)
    objects: list[BoxSpec] = field(default_factory=list)  # graspable
    robots: list[RobotSpec] = field(default_factory=list)
    cameras: list[CameraSpec] = field(default_factory=list)
    controlled: str | None = None
    primary_camera: str | None = None
    physics_hz: float = 100.0
    background_color: BGR = (90, 90, 90)
    source: str = "<code>"

    def check(self) -> None:
        """Cross-field checks for scenes built in code (the YAML path checks as it reads)."""
        where = self.source
        for kind, items in (
            ("walls", self.walls), ("obstacles", self.obstacles), ("objects", self.objects),
            ("robots", self.robots), ("cameras", self.cameras),
        ):  # fmt: skip
            for it in items:
                check_name(where, kind, it.name)
        _check_unique_names(
            where,
            (
                ("walls", self.walls),
                ("obstacles", self.obstacles),
                ("objects", self.objects),
                ("robots", self.robots),
            ),
        )
        _check_counts(self)
        _check_robot_types(where, self.robots)
        robots = {r.name for r in self.robots}
        _check_markers(where, self.markers, robots, robots | {o.name for o in self.objects})
        cams = _check_cameras(where, self.cameras, robots)
        if self.controlled is not None and self.controlled not in robots:
            raise SceneError(f"{where}: controlled: no robot named {self.controlled!r}")
        if self.primary_camera is not None and self.primary_camera not in cams:
            raise SceneError(f"{where}: primary_camera: no camera named {self.primary_camera!r}")
        if not MIN_PHYSICS_HZ <= self.physics_hz <= MAX_PHYSICS_HZ:
            raise SceneError(
                f"{where}: physics_hz: must be in [{MIN_PHYSICS_HZ:g}, {MAX_PHYSICS_HZ:g}]", where
            )


def check_name(where: str, kind: str, name: object) -> None:
    """Raise unless ``name`` is 1-64 letters, digits, '_' or '-' (not starting with '-')."""
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        raise SceneError(
            f"{where}: {kind}: name {str(name)[:80]!r} is not allowed; use 1-64 letters, "
            "digits, '_' or '-' (names become file names and ROS topics)",
            where,
        )


# --- checks of a scene built in code ------------------------------------------------
def _check_unique_names(
    where: str, groups: Iterable[tuple[str, Sequence[WallSpec | BoxSpec | RobotSpec]]]
) -> None:
    """Raise for a wall, obstacle, object or robot name used twice (across all of them)."""
    names: set[str] = set()
    for kind, items in groups:
        for it in items:
            if it.name in names:
                raise SceneError(f"{where}: {kind}.{it.name}: the name is used twice")
            names.add(it.name)


def _check_robot_types(where: str, robots: list[RobotSpec]) -> None:
    """Raise for a robot whose type the simulator has no model of."""
    for r in robots:
        if r.type not in ROBOT_MODELS:
            raise SceneError(
                f"{where}: robots.{r.name}.type: unknown robot type {r.type!r}; "
                f"valid types: {', '.join(sorted(ROBOT_MODELS))}"
            )


def _canonical_dictionary(name: str, prefix: str) -> str:
    """The canonical name of a marker's dictionary; ``prefix`` names the marker in the error."""
    try:
        return canonical_dictionary_name(name)
    except MarkerServoError as exc:
        raise SceneError(f"{prefix}.dictionary: {exc}") from None


def _check_marker(
    prefix: str, m: MarkerSpec, seen: set[int], robots: set[str], mounts: set[str]
) -> None:
    """Raise for a marker id outside its dictionary or in ``seen``, a bad size or a bad name."""
    n = dictionary_size(m.dictionary)
    if not 0 <= m.id < n:
        raise SceneError(f"{prefix}.id: marker id {m.id} is not in {m.dictionary} (ids 0..{n - 1})")
    if m.id in seen:
        raise SceneError(f"{prefix}.id: marker id {m.id} is used twice in the scene")
    if not (math.isfinite(m.size) and m.size > 0):
        raise SceneError(f"{prefix}.size: must be a positive length in metres, got {m.size}")
    if m.motion is not None and m.motion.face is not None and m.motion.face not in robots:
        raise SceneError(f"{prefix}.motion.face: no robot named {m.motion.face!r}")
    if m.mount is not None and m.mount not in mounts:
        raise SceneError(
            f"{prefix}.mount: no robot or object named {m.mount!r} (have {sorted(mounts)})"
        )


def _check_markers(
    where: str, markers: list[MarkerSpec], robots: set[str], mounts: set[str]
) -> None:
    """Check every marker in order, setting its dictionary to the canonical name."""
    seen: set[int] = set()
    for i, m in enumerate(markers):
        prefix = f"{where}: markers[{i}]"
        m.dictionary = _canonical_dictionary(m.dictionary, prefix)
        _check_marker(prefix, m, seen, robots, mounts)
        seen.add(m.id)


def _check_camera(where: str, c: CameraSpec, robots: set[str]) -> None:
    """Raise for a camera on an unknown robot, with no or too large an image size, or a bad
    fps, latency or blur."""
    w = f"{where}: cameras.{c.name}"
    if c.robot is not None and c.robot not in robots:
        raise SceneError(f"{w}.robot: no robot named {c.robot!r}")
    if c.model.width is None or c.model.height is None:
        raise SceneError(f"{w}.intrinsics: width and height are required")
    width, height = c.model.width, c.model.height
    if max(width, height) > MAX_IMAGE_SIDE or width * height > MAX_IMAGE_PIXELS:
        raise SceneError(
            f"{w}.intrinsics: image {width}x{height} is larger than the simulator renders "
            f"(sides up to {MAX_IMAGE_SIDE}, at most {MAX_IMAGE_PIXELS} pixels: 4096x2160)",
            where,
        )
    if not (MIN_FPS <= c.fps <= MAX_FPS and 0 <= c.latency <= MAX_LATENCY):
        raise SceneError(
            f"{w}: fps must be in [{MIN_FPS:g}, {MAX_FPS:g}] and latency in [0, {MAX_LATENCY:g}] s",
            where,
        )
    if c.effects.exposure > MAX_EXPOSURE or c.effects.blur_samples > MAX_BLUR_SAMPLES:
        raise SceneError(
            f"{w}.effects: exposure must be at most {MAX_EXPOSURE:g} s and blur_samples at "
            f"most {MAX_BLUR_SAMPLES}",
            where,
        )
    in_flight = (math.ceil(c.fps * c.latency) + 1) * width * height * 3
    if in_flight > MAX_IN_FLIGHT_BYTES:
        raise SceneError(
            f"{w}.latency: {c.latency:g} s at {c.fps:g} fps keeps {in_flight / 2**20:.0f} MB "
            f"of {width}x{height} frames in flight (at most {MAX_IN_FLIGHT_BYTES // 2**20}); "
            "lower the latency, the fps or the image size",
            where,
        )


def _pixel_rate(c: CameraSpec) -> float:
    """Pixels camera ``c`` renders per simulated second."""
    renders = c.effects.blur_samples if c.effects.exposure > 0 else 1
    return c.fps * (c.model.width or 0) * (c.model.height or 0) * renders


def _check_cameras(where: str, cameras: list[CameraSpec], robots: set[str]) -> set[str]:
    """Check every camera in order (names used once, at most MAX_CAMERAS, together within
    MAX_PIXEL_RATE); returns the camera names."""
    if len(cameras) > MAX_CAMERAS:
        raise SceneError(
            f"{where}: cameras: {len(cameras)} cameras, the simulator renders at most "
            f"{MAX_CAMERAS}",
            where,
        )
    cams: set[str] = set()
    for c in cameras:
        if c.name in cams:
            raise SceneError(f"{where}: cameras.{c.name}: the name is used twice")
        cams.add(c.name)
        _check_camera(where, c, robots)
    rate = sum(_pixel_rate(c) for c in cameras)
    if rate > MAX_PIXEL_RATE:
        raise SceneError(
            f"{where}: cameras: together they render {rate / 1e6:.0f} Mpx per simulated "
            f"second (fps x width x height, x blur_samples with exposure), at most "
            f"{MAX_PIXEL_RATE / 1e6:.0f} (4096x2160 at 30 fps); lower fps, sizes or blur",
            where,
        )
    return cams


def _check_counts(scene: Scene) -> None:
    """Raise for more robots or bodies than a run can step in reasonable time."""
    where = scene.source
    if len(scene.robots) > MAX_ROBOTS:
        raise SceneError(
            f"{where}: robots: {len(scene.robots)} robots, at most {MAX_ROBOTS}", where
        )
    if len(scene.markers) > MAX_MARKERS:
        raise SceneError(
            f"{where}: markers: {len(scene.markers)} markers, at most {MAX_MARKERS}", where
        )
    bodies = len(scene.walls) + len(scene.obstacles) + len(scene.objects)
    if bodies > MAX_BODIES:
        raise SceneError(
            f"{where}: walls, obstacles, objects: {bodies} bodies (room walls included), at "
            f"most {MAX_BODIES}",
            where,
        )


# --- YAML ---------------------------------------------------------------------------
def list_scenes() -> list[str]:
    """Names of the built-in scenes."""
    return sorted(p.stem for p in SCENES_DIR.glob("*.yaml"))


def resolve_scene(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix.lower() in (".yaml", ".yml") or p.exists():
        if not p.is_file():
            raise SceneError(f"scene file {p} does not exist")
        return p
    builtin = SCENES_DIR / f"{name_or_path}.yaml"
    if builtin.is_file():
        return builtin
    raise SceneError(
        f"unknown scene {str(name_or_path)!r}; built-in scenes: {', '.join(list_scenes())}, "
        "or give the path of a .yaml file"
    )


def read_scene_dict(path: Path) -> dict[str, Any]:
    """The mapping a scene file holds (size, encoding and YAML checked; no aliases)."""
    try:
        size = path.stat().st_size
        if size > MAX_SCENE_BYTES:
            raise SceneError(
                f"{path.name}: {size} bytes, too large for a scene file (limit {MAX_SCENE_BYTES})",
                path.name,
            )
        # utf-8-sig: a BOM (Windows editors write one) is not part of the first key
        data = load_no_aliases(path.read_text(encoding="utf-8-sig"), "scene files")
    except AliasError as exc:
        raise SceneError(f"{path.name}: {exc}", path.name) from None
    except (yaml.YAMLError, UnicodeDecodeError, ValueError) as exc:
        # ValueError: a value Python cannot hold (a 5000-digit integer, a bad date)
        raise SceneError(
            f"{path.name}: not a valid YAML file ({_yaml_problem(exc)}); fix it there",
            path.name,
        ) from None
    except RecursionError:
        raise SceneError(
            f"{path.name}: YAML nested too deeply for a scene file", path.name
        ) from None
    except OSError as exc:
        raise SceneError(
            f"{path.name}: cannot read the scene file ({exc.strerror})", path.name
        ) from None
    if not isinstance(data, dict):
        raise SceneError(
            f"{path.name}: a scene file must be a YAML mapping (keys like robots:, markers:), "
            f"got {type(data).__name__}",
            path.name,
        )
    return data


def _yaml_problem(exc: Exception) -> str:
    """Where and what, in a few words ("line 3: found character '\\t' ...")."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc) or type(exc).__name__
    why = " ".join(str(problem).split())[:160]
    return f"line {mark.line + 1}: {why}" if mark is not None else why


def deep_merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def load_scene(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scene:
    """Read a built-in scene by name or a YAML file; ``overrides`` are deep-merged first."""
    path = resolve_scene(name_or_path)
    data = read_scene_dict(path)
    if overrides:
        data = deep_merge(data, overrides)
    return validate(data, source=path.name, base_dir=path.parent)


_TOP_KEYS = {
    "name", "description", "physics_hz", "background", "floor", "room", "walls", "markers",
    "obstacles", "objects", "robots", "cameras", "controlled", "primary_camera",
}  # fmt: skip


def _show(v: Any) -> str:
    """A value for a one-line message: its repr, cut to 80 characters."""
    try:
        r = repr(v)
    except ValueError:  # an integer of more digits than Python prints
        r = f"<an integer of over {sys.get_int_max_str_digits()} digits>"
    return r if len(r) <= 80 else r[:77] + "..."


def _magnitude(v: Any) -> float | None:
    """A YAML number as a float (an integer too large for one: +-inf), None if not one."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    if isinstance(v, int) and abs(v) > 1e300:  # float() of 10**400 raises OverflowError
        return math.inf if v > 0 else -math.inf
    return float(v)


def _within(v: Any, limit: float) -> float | None:
    """``v`` as a float within +-``limit`` (so finite), or None."""
    x = _magnitude(v)
    return x if x is not None and abs(x) <= limit else None


class _Ctx:
    def __init__(self, source: str, base_dir: Path | None) -> None:
        self.source = source
        self.base_dir = base_dir

    def err(self, where: str, msg: str) -> SceneError:
        return SceneError(f"{self.source}: {where}: {msg}", self.source)

    def mapping(self, v: Any, where: str, keys: str | None = None) -> dict[str, Any]:
        """A mapping; with ``keys`` (space-separated), any other key is an error (typos)."""
        if v is None:
            return {}
        if not isinstance(v, dict):
            raise self.err(where, f"expected a mapping, got {type(v).__name__}")
        if keys is not None:
            allowed = keys.split()
            bad = [str(k) for k in v if k not in allowed]
            if bad:
                raise self.err(
                    f"{where}.{bad[0][:80]}", f"unknown key; allowed here: {', '.join(allowed)}"
                )
        return v

    def number(
        self, d: Mapping[str, Any], key: str, where: str, default: float | None = None,
        positive: bool = False, nonneg: bool = False, at_most: float | None = None,
        at_least: float | None = None,
    ) -> float:  # fmt: skip
        if key not in d or d[key] is None:
            if default is None:
                raise self.err(f"{where}.{key}", "is required")
            return default
        v = d[key]
        x = _magnitude(v)
        if x is None or math.isnan(x):
            raise self.err(f"{where}.{key}", f"must be a number, got {_show(v)}")
        if positive and x <= 0:
            raise self.err(f"{where}.{key}", f"must be positive, got {_show(v)}")
        if nonneg and x < 0:
            raise self.err(f"{where}.{key}", f"must not be negative, got {_show(v)}")
        low = -MAX_ABS if at_least is None else at_least
        high = MAX_ABS if at_most is None else at_most
        if x < low:
            raise self.err(f"{where}.{key}", f"must be at least {low:g}, got {_show(v)}")
        if x > high:
            raise self.err(f"{where}.{key}", f"must be at most {high:g}, got {_show(v)}")
        return x

    def integer(
        self, d: Mapping[str, Any], key: str, where: str, default: int | None = None,
        low: int = 1, high: int | None = None,
    ) -> int:  # fmt: skip
        """A whole number in low..high (1.0 is accepted, 1.5 is not)."""
        if key not in d or d[key] is None:
            if default is None:
                raise self.err(f"{where}.{key}", "is required")
            return default
        v = d[key]
        top = MAX_ABS if high is None else high
        x = _within(v, MAX_ABS)
        if x is None or x != int(x) or not low <= x <= top:
            raise self.err(
                f"{where}.{key}", f"must be a whole number in {low}..{top:g}, got {_show(v)}"
            )
        return int(x)

    def flag(self, d: Mapping[str, Any], key: str, where: str, default: bool) -> bool:
        v = d.get(key)
        if v is None:
            return default
        if not isinstance(v, bool):
            raise self.err(f"{where}.{key}", f"must be true or false, got {_show(v)}")
        return v

    def text(self, v: Any, where: str, default: str) -> str:
        if v is None:
            return default
        if not isinstance(v, str) or len(v) > MAX_TEXT:
            raise self.err(where, f"must be text of at most {MAX_TEXT} characters, got {_show(v)}")
        return v

    def ref(self, v: Any, where: str, names: Iterable[str], what: str) -> str:
        """``v`` is the name of one of ``names`` (a robot, an object...)."""
        have = sorted(names)
        if not isinstance(v, str) or v not in have:
            listed = ", ".join(have[:20]) + (", ..." if len(have) > 20 else "")
            raise self.err(where, f"no {what} named {_show(v)} (have: {listed or 'none'})")
        return v

    def vector(
        self, v: Any, n: int | tuple[int, ...], where: str, limit: float = MAX_ABS
    ) -> list[float]:
        """A list of ``n`` numbers, each within +-``limit``."""
        ns = (n,) if isinstance(n, int) else n
        if not isinstance(v, list | tuple) or len(v) not in ns:
            raise self.err(
                where, f"expected a list of {' or '.join(map(str, ns))} numbers, got {_show(v)}"
            )
        out = []
        for x in v:
            f = _within(x, limit)
            if f is None:
                raise self.err(
                    where, f"expected numbers between {-limit:g} and {limit:g}, got {_show(x)}"
                )
            out.append(f)
        return out

    def color(self, v: Any, where: str, default: BGR) -> BGR:
        if v is None:
            return default
        if isinstance(v, str):
            key = v.strip().lower().replace(" ", "").replace("_", "")
            if key in COLORS:
                return COLORS[key]
            raise self.err(
                where, f"unknown colour {_show(v)}; use [r, g, b] or one of {sorted(COLORS)}"
            )
        rgb = self.vector(v, 3, where)
        if any(not 0 <= c <= 255 for c in rgb):
            raise self.err(where, f"colour components must be 0..255, got {_show(v)}")
        return (round(rgb[2]), round(rgb[1]), round(rgb[0]))

    def path(self, v: Any, where: str) -> Path:
        if not isinstance(v, str) or not v or "\0" in v:
            raise self.err(where, f"expected a file path, got {_show(v)}")
        p = Path(v).expanduser()
        if not p.is_absolute() and self.base_dir is not None:
            p = self.base_dir / p
        if not p.is_file():
            raise self.err(where, f"file {_show(str(p))} does not exist")
        return p


def _pose_from(ctx: _Ctx, d: Mapping[str, Any], where: str) -> Mat:
    """One of ``pose: {xyz, rpy_deg}``, ``upright: {x, y, z, facing_deg}``,
    ``flat: {x, y, z, heading_deg}`` (marker/plane frames: x right, y up, z out of face)."""
    forms = [k for k in ("pose", "upright", "flat") if k in d]
    if len(forms) != 1:
        raise ctx.err(where, "give exactly one of pose:, upright: or flat:")
    form = forms[0]
    p = ctx.mapping(d[form], f"{where}.{form}", _FORM_KEYS[form])
    w = f"{where}.{form}"
    if form == "pose":
        xyz = ctx.vector(p.get("xyz"), 3, f"{w}.xyz")
        rpy = ctx.vector(p.get("rpy_deg", [0, 0, 0]), 3, f"{w}.rpy_deg")
        r, pi, y = (math.radians(a) for a in rpy)
        return se3(rot_z(y) @ rot_y(pi) @ rot_x(r), xyz)
    x = ctx.number(p, "x", w, 0.0)
    y = ctx.number(p, "y", w, 0.0)
    z = ctx.number(p, "z", w, 0.0)
    if form == "upright":
        return upright_pose(x, y, z, math.radians(ctx.number(p, "facing_deg", w, 0.0)))
    return flat_pose(x, y, z, math.radians(ctx.number(p, "heading_deg", w, 0.0)))


def upright_pose(x: float, y: float, z: float, facing: float) -> Mat:
    """A vertical plane at (x, y, z) whose face looks towards heading ``facing`` (y up)."""
    zc = np.array([math.cos(facing), math.sin(facing), 0.0])
    yc = np.array([0.0, 0.0, 1.0])
    return se3(np.column_stack([np.cross(yc, zc), yc, zc]), [x, y, z])


def flat_pose(x: float, y: float, z: float, heading: float) -> Mat:
    """A horizontal plane facing up; its x axis points along ``heading`` (so
    ``pose.yaw_of(T) == heading``)."""
    xc = np.array([math.cos(heading), math.sin(heading), 0.0])
    zc = np.array([0.0, 0.0, 1.0])
    return se3(np.column_stack([xc, np.cross(zc, xc), zc]), [x, y, z])


def _path_mode(ctx: _Ctx, v: Any, where: str, default: PathMode) -> PathMode:
    if v is None:
        return default
    if v not in ("loop", "pingpong", "once"):
        raise ctx.err(where, f"must be loop, pingpong or once, got {v!r}")
    mode: PathMode = v
    return mode


def _named(
    ctx: _Ctx, data: Any, key: str, keys: str | None = None, most: int = MAX_BODIES
) -> list[tuple[str, dict[str, Any]]]:
    """The entries of a ``NAME: {...}`` section (at most ``most``, checked before any is
    read: a file of 20,000 walls is refused at once)."""
    d = ctx.mapping(data, key)
    if len(d) > most:
        raise ctx.err(key, f"{len(d)} entries, at most {most}")
    out = []
    for name, spec in d.items():
        # an integer key (robots: {1: ...}) is a name; a list, a float or null is not
        shown = str(name) if isinstance(name, int) and not isinstance(name, bool) else name
        check_name(ctx.source, key, shown)
        out.append((str(name), ctx.mapping(spec, f"{key}.{name}", keys)))
    return out


def _box(ctx: _Ctx, name: str, s: dict[str, Any], where: str, color: BGR) -> BoxSpec:
    c = ctx.vector(s.get("center"), 2, f"{where}.center")
    size = ctx.vector(s.get("size"), 3, f"{where}.size")
    if any(v <= 0 for v in size):
        raise ctx.err(f"{where}.size", f"box sizes must be positive, got {size}")
    return BoxSpec(
        name=name,
        center=(c[0], c[1]),
        size=(size[0], size[1], size[2]),
        yaw=math.radians(ctx.number(s, "yaw_deg", where, 0.0)),
        z0=ctx.number(s, "z", where, 0.0, nonneg=True),
        color=ctx.color(s.get("color"), f"{where}.color", color),
        collidable=ctx.flag(s, "collidable", where, True),
    )


_FORM_KEYS = {"pose": "xyz rpy_deg", "upright": "x y z facing_deg", "flat": "x y z heading_deg"}
_BOX_KEYS = "center size yaw_deg z color collidable"
_ROBOT_KEYS = "type pose controlled path path_speed path_mode noise limits color"
_CAMERA_KEYS = "robot mount position look_at roll_deg intrinsics fps latency effects"

_FACES = {
    "+x": (0, 1.0), "-x": (0, -1.0), "+y": (1, 1.0), "-y": (1, -1.0), "top": (2, 1.0),
}  # fmt: skip


def face_pose(box: BoxSpec, face: str, offset: tuple[float, float] = (0.0, 0.0)) -> Mat:
    """T_object_marker for a marker centred on a face of a box (object frame: footprint
    centre at the bottom, x along the box's x). Side markers stand upright."""
    axis, sign = _FACES[face]
    half = [s / 2 for s in box.size]
    du, dv = offset
    lift = 0.0005  # just off the face
    if axis == 2:
        return flat_pose(du, dv, box.size[2] + lift, 0.0)
    facing = (
        (0.0 if sign > 0 else math.pi) if axis == 0 else (math.pi / 2 if sign > 0 else -math.pi / 2)
    )
    T = upright_pose(0.0, 0.0, half[2] + dv, facing)
    n = T[:3, 2]
    T[:3, 3] += n * (half[axis] + lift) + T[:3, 0] * du
    return T


def _camera_model(ctx: _Ctx, d: Any, where: str) -> CameraModel:
    if d is None:
        raise ctx.err(
            where, "missing intrinsics: give hfov_deg + width + height, K + dist, or file"
        )
    s = ctx.mapping(d, where, "width height hfov_deg K dist model file")
    if "file" in s:
        try:
            model = CameraModel.load(ctx.path(s["file"], f"{where}.file"))
        except MarkerServoError as exc:
            if isinstance(exc, SceneError):
                raise
            raise ctx.err(f"{where}.file", str(exc)) from None
        if model.width is None or model.height is None:
            if "width" in s and "height" in s:
                model = model.with_size(*_image_size(ctx, s, where))
            else:
                raise ctx.err(where, "the calibration file has no image size; add width, height")
        return model
    if "width" not in s or "height" not in s:
        raise ctx.err(where, "missing intrinsics: width and height are required")
    w, h = _image_size(ctx, s, where)
    kind = s.get("model", "plumb_bob")
    if kind not in ("plumb_bob", "fisheye"):
        raise ctx.err(f"{where}.model", f"must be plumb_bob or fisheye, got {_show(kind)}")
    dist = s.get("dist")
    try:
        if "hfov_deg" in s:
            hfov = ctx.number(s, "hfov_deg", where, positive=True)
            if hfov >= 180:
                raise ctx.err(f"{where}.hfov_deg", f"must be below 180 degrees, got {hfov:g}")
            m = CameraModel.from_fov(w, h, hfov)
            if dist is not None or kind != "plumb_bob":
                m = CameraModel(
                    m.K, np.asarray(ctx.vector(dist or [0, 0, 0, 0], (4, 5, 8), f"{where}.dist")),
                    w, h, kind,
                )  # fmt: skip
            return m
        if "K" in s:
            kv = ctx.vector(s["K"], (4, 9), f"{where}.K", limit=MAX_FOCAL)
            K = (
                np.array([[kv[0], 0, kv[2]], [0, kv[1], kv[3]], [0, 0, 1.0]])
                if len(kv) == 4
                else np.array(kv).reshape(3, 3)
            )
            dv = np.asarray(ctx.vector(dist, (4, 5, 8), f"{where}.dist")) if dist else np.zeros(0)
            return CameraModel(K, dv, w, h, kind)
    except MarkerServoError as exc:
        if isinstance(exc, SceneError):
            raise  # names the scene and the field already
        raise ctx.err(where, str(exc)) from None
    raise ctx.err(where, "missing intrinsics: give hfov_deg, K (fx, fy, cx, cy or 3x3) or file")


def _image_size(ctx: _Ctx, s: Mapping[str, Any], where: str) -> tuple[int, int]:
    """``width`` and ``height``: whole pixels, each at most MAX_IMAGE_SIDE."""
    w = ctx.integer(s, "width", where, low=1, high=MAX_IMAGE_SIDE)
    h = ctx.integer(s, "height", where, low=1, high=MAX_IMAGE_SIDE)
    return w, h


def _robot_spec(scene: Scene, robot: str) -> RobotTypeSpec:
    """The registry entry (``markerservo.robots.RobotSpec``) of a scene robot's type."""
    return ROBOTS[next(r.type for r in scene.robots if r.name == robot)]


def _robot_marker_default(mount: Mapping[str, Any], robot_names: set[str]) -> bool:
    """``mount: {robot: NAME}`` with no pose: the robot type's own marker mount."""
    robot = mount.get("robot")
    return (
        isinstance(robot, str)
        and robot in robot_names
        and not any(k in mount for k in ("pose", "upright", "flat"))
    )


def _default_marker_pose(ctx: _Ctx, scene: Scene, robot: str, where: str) -> Mat:
    spec = _robot_spec(scene, robot)
    mk = spec.marker
    if mk is None:
        raise ctx.err(
            where,
            f"a {spec.type} has no default marker mount; give pose:, upright: or flat:",
        )
    if mk.kind == "upright":
        return upright_pose(mk.x, mk.y, mk.z, mk.heading)
    return flat_pose(mk.x, mk.y, mk.z, mk.heading)


def _camera_pose(ctx: _Ctx, s: dict[str, Any], where: str, onboard: bool) -> Mat:
    if onboard:
        m = ctx.mapping(s.get("mount"), f"{where}.mount", "x y z pitch_deg yaw_deg")
        w = f"{where}.mount"
        x, y, z = (ctx.number(m, k, w, 0.0) for k in ("x", "y", "z"))
        pitch = math.radians(ctx.number(m, "pitch_deg", w, 0.0))
        yaw = math.radians(ctx.number(m, "yaw_deg", w, 0.0))
        return se3(rot_z(yaw) @ forward_camera(pitch=pitch)[:3, :3], [x, y, z])
    if "position" not in s:
        raise ctx.err(where, "a fixed camera needs position: [x, y, z] and look_at: [x, y, z]")
    pos = np.array(ctx.vector(s.get("position"), 3, f"{where}.position"))
    tgt = np.array(ctx.vector(s.get("look_at"), 3, f"{where}.look_at"))
    try:
        return look_at(pos, tgt, math.radians(ctx.number(s, "roll_deg", where, 0.0)))
    except SceneError as exc:
        if exc.source == ctx.source:
            raise
        raise ctx.err(f"{where}.look_at", f"{exc}; look at another point") from None


def look_at(position: Mat, target: Mat, roll: float = 0.0) -> Mat:
    """T_world_cam of a camera at ``position`` looking at ``target``, image x level.

    Looking straight down, the image's right points along world heading ``roll`` (0: world
    +x right and +y up, the usual map view)."""
    z = np.asarray(target, dtype=np.float64) - np.asarray(position, dtype=np.float64)
    if np.linalg.norm(z) < 1e-9:
        raise SceneError("camera position and look_at are the same point")
    z /= np.linalg.norm(z)
    if abs(float(z[2])) > 0.999:
        x = np.array([math.cos(roll), math.sin(roll), 0.0])
        x -= z * float(np.dot(x, z))
    else:
        x = np.cross(z, np.array([0.0, 0.0, 1.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return se3(np.column_stack([x, y, z]), position)


def _effects(ctx: _Ctx, d: Any, where: str) -> Effects:
    s = ctx.mapping(d, where)
    known = {
        "noise_sigma",
        "brightness",
        "contrast",
        "gamma",
        "exposure",
        "blur_samples",
        "jpeg_quality",
        "lighting_swing",
        "lighting_period",
    }
    bad = sorted(str(k) for k in set(s) - known)
    if bad:
        raise ctx.err(where, f"unknown effect(s) {_show(bad)}; known: {sorted(known)}")
    try:
        jq = s.get("jpeg_quality")
        return Effects(
            noise_sigma=ctx.number(s, "noise_sigma", where, 0.0, nonneg=True, at_most=255),
            brightness=ctx.number(s, "brightness", where, 0.0, at_least=-255, at_most=255),
            contrast=ctx.number(s, "contrast", where, 1.0, positive=True, at_most=100),
            gamma=ctx.number(s, "gamma", where, 1.0, positive=True, at_most=10),
            exposure=ctx.number(s, "exposure", where, 0.0, nonneg=True, at_most=MAX_EXPOSURE),
            blur_samples=ctx.integer(s, "blur_samples", where, 4, high=MAX_BLUR_SAMPLES),
            jpeg_quality=None if jq is None else ctx.integer(s, "jpeg_quality", where, high=100),
            lighting_swing=ctx.number(s, "lighting_swing", where, 0.0, nonneg=True, at_most=255),
            lighting_period=ctx.number(s, "lighting_period", where, 30.0, at_least=0.1),
        )
    except MarkerServoError as exc:
        if isinstance(exc, SceneError) and exc.source == ctx.source:
            raise  # names the scene and the field already
        raise ctx.err(where, str(exc)) from None


def _marker(
    ctx: _Ctx, scene: Scene, raw: Any, where: str, obj: str | None, seen: dict[int, str]
) -> MarkerSpec:
    robot_names = {r.name for r in scene.robots}
    m = ctx.mapping(
        raw, where, "id size dictionary quiet_cells pose upright flat mount motion face offset"
    )
    if "id" not in m or isinstance(m["id"], bool) or not isinstance(m["id"], int):
        raise ctx.err(f"{where}.id", f"a marker needs an integer id, got {_show(m.get('id'))}")
    dictionary = m.get("dictionary", "DICT_5X5_250")
    if not isinstance(dictionary, str):
        raise ctx.err(f"{where}.dictionary", f"expected a dictionary name, got {_show(dictionary)}")
    try:
        dname = canonical_dictionary_name(dictionary)
    except MarkerServoError as exc:
        raise ctx.err(f"{where}.dictionary", str(exc)) from None
    mid = int(m["id"])
    n = dictionary_size(dname)
    if not 0 <= mid < n:
        raise ctx.err(f"{where}.id", f"marker id {_show(mid)} is not in {dname} (ids 0..{n - 1})")
    if mid in seen:
        raise ctx.err(f"{where}.id", f"marker id {mid} is already used by {seen[mid]}")
    seen[mid] = where
    size = ctx.number(m, "size", where, positive=True, at_most=MAX_MARKER_SIZE)
    quiet = ctx.number(m, "quiet_cells", where, 1.0, nonneg=True, at_most=MAX_QUIET_CELLS)
    mount: str | None = obj
    if obj is not None:
        face = m.get("face", "-x")
        if not isinstance(face, str) or face not in _FACES:
            raise ctx.err(f"{where}.face", f"must be one of {sorted(_FACES)}, got {_show(face)}")
        off = ctx.vector(m.get("offset", [0, 0]), 2, f"{where}.offset")
        box = next(b for b in scene.objects if b.name == obj)
        T = face_pose(box, face, (off[0], off[1]))
    else:
        src = m
        if "mount" in m:
            mm = ctx.mapping(m["mount"], f"{where}.mount", "robot object pose upright flat")
            mount = _mount_name(ctx, scene, mm, f"{where}.mount")
            src = mm
            where = f"{where}.mount"
        if _robot_marker_default(src, robot_names):
            T = _default_marker_pose(ctx, scene, str(src["robot"]), where)
        else:
            T = _pose_from(ctx, src, where)
    spec = MarkerSpec(mid, size, T, dname, mount, None, quiet)
    if m.get("motion") is not None:
        mo = ctx.mapping(m["motion"], f"{where}.motion", "path speed mode face")
        pts = mo.get("path")
        if not isinstance(pts, list) or len(pts) < 2:
            raise ctx.err(f"{where}.motion.path", "give at least two [x, y(, z)] points")
        z0 = float(T[2, 3])
        path = []
        for i, p in enumerate(pts):
            v = ctx.vector(p, (2, 3), f"{where}.motion.path[{i}]")
            path.append(v if len(v) == 3 else [v[0], v[1], z0])
        spec.motion = MarkerMotion(
            np.array(path),
            ctx.number(mo, "speed", f"{where}.motion", positive=True, at_most=MAX_SPEED),
            _path_mode(ctx, mo.get("mode"), f"{where}.motion.mode", "pingpong"),
        )
        face = mo.get("face")
        if face is not None:
            spec.motion.face = ctx.ref(face, f"{where}.motion.face", robot_names, "robot")
    return spec


def _mount_name(ctx: _Ctx, scene: Scene, mm: Mapping[str, Any], where: str) -> str:
    """The robot or object a ``mount:`` names (exactly one of ``robot:``, ``object:``)."""
    kinds = [k for k in ("robot", "object") if mm.get(k) is not None]
    if len(kinds) != 1:
        raise ctx.err(where, "give exactly one of robot: NAME or object: NAME")
    names = (
        [r.name for r in scene.robots] if kinds[0] == "robot" else [o.name for o in scene.objects]
    )
    return ctx.ref(mm[kinds[0]], f"{where}.{kinds[0]}", names, kinds[0])


def _check_top_keys(ctx: _Ctx, data: Mapping[str, Any]) -> None:
    """Raise for top-level keys a scene does not have (typos)."""
    unknown = sorted(str(k)[:80] for k in set(data) - _TOP_KEYS)
    if unknown:
        raise ctx.err(
            ", ".join(unknown[:5]) + (", ..." if len(unknown) > 5 else ""),
            f"unknown key(s); a scene has {', '.join(sorted(_TOP_KEYS))}",
        )


def _floor_texture(ctx: _Ctx, v: Any) -> NDArray[np.uint8]:
    """The floor texture image (BGR) read from the file ``floor.texture`` names."""
    import cv2

    p = ctx.path(v, "floor.texture")
    img = cv2.imread(str(p), cv2.IMREAD_COLOR)
    if img is None:
        raise ctx.err("floor.texture", f"cannot read image {p}")
    return np.asarray(img, dtype=np.uint8)


def _floor(ctx: _Ctx, fl: Mapping[str, Any]) -> FloorSpec:
    """The floor from the ``floor:`` mapping: colour, extent and texture."""
    ext = fl.get("extent")
    floor = FloorSpec(color=ctx.color(fl.get("color"), "floor.color", (150, 160, 165)))
    if ext is not None:
        e = ctx.vector(ext, 4, "floor.extent")
        if not (e[0] < e[2] and e[1] < e[3]):
            raise ctx.err(
                "floor.extent", f"must be [x0, y0, x1, y1] with x0 < x1, y0 < y1, got {e}"
            )
        floor.extent = (e[0], e[1], e[2], e[3])
    if "texture" in fl:
        floor.texture = _floor_texture(ctx, fl["texture"])
    return floor


def _room(ctx: _Ctx, raw: Any) -> tuple[list[WallSpec], tuple[float, float, float, float]]:
    """The four boundary walls of ``room:`` and the floor extent it implies (0.5 m margin)."""
    r = ctx.mapping(raw, "room", "size center wall_height wall_color")
    size = ctx.vector(r.get("size"), 2, "room.size")
    if min(size) < 0.01:
        raise ctx.err("room.size", f"must be at least 0.01 m each way, got {size}")
    cx, cy = ctx.vector(r.get("center", [0, 0]), 2, "room.center")
    hgt = ctx.number(r, "wall_height", "room", 0.5, positive=True)
    col = ctx.color(r.get("wall_color"), "room.wall_color", (200, 205, 210))
    hx, hy = size[0] / 2, size[1] / 2
    pts = [(cx - hx, cy - hy), (cx + hx, cy - hy), (cx + hx, cy + hy), (cx - hx, cy + hy)]
    walls = [
        WallSpec(f"room_wall_{k}", pts[k], pts[(k + 1) % 4], hgt, 0.05, col, True) for k in range(4)
    ]
    m = 0.5
    return walls, (cx - hx - m, cy - hy - m, cx + hx + m, cy + hy + m)


def _wall(ctx: _Ctx, name: str, s: dict[str, Any]) -> WallSpec:
    """One entry of ``walls:``."""
    w = f"walls.{name}"
    a = ctx.vector(s.get("from"), 2, f"{w}.from")
    b = ctx.vector(s.get("to"), 2, f"{w}.to")
    return WallSpec(
        name, (a[0], a[1]), (b[0], b[1]),
        ctx.number(s, "height", w, 0.5, positive=True),
        ctx.number(s, "thickness", w, 0.05, positive=True),
        ctx.color(s.get("color"), f"{w}.color", (200, 205, 210)),
    )  # fmt: skip


def _robot_path(ctx: _Ctx, s: dict[str, Any], w: str) -> tuple[Mat, float, PathMode]:
    """A scripted robot's waypoints (Nx2), speed and mode."""
    pts = s["path"]
    if not isinstance(pts, list) or len(pts) < 2:
        raise ctx.err(f"{w}.path", "give a list of at least two [x, y] waypoints")
    path = np.array([ctx.vector(p, 2, f"{w}.path[{i}]") for i, p in enumerate(pts)])
    speed = ctx.number(s, "path_speed", w, 0.1, positive=True, at_most=MAX_SPEED)
    return path, speed, _path_mode(ctx, s.get("path_mode"), f"{w}.path_mode", "loop")


def _robot(ctx: _Ctx, name: str, s: dict[str, Any]) -> RobotSpec:
    """One entry of ``robots:``: type, pose, path, noise, limits and colour."""
    w = f"robots.{name}"
    typ = s.get("type")
    if not isinstance(typ, str) or typ not in ROBOT_MODELS:
        raise ctx.err(
            f"{w}.type",
            f"unknown robot type {_show(typ)}; valid types: {', '.join(sorted(ROBOT_MODELS))}",
        )
    pose = ctx.vector(s.get("pose", [0, 0, 0]), 3, f"{w}.pose")
    rs = RobotSpec(name, str(typ), pose[0], pose[1], math.radians(pose[2]))
    if s.get("path") is not None:
        rs.path, rs.path_speed, rs.path_mode = _robot_path(ctx, s, w)
    noise = ctx.mapping(s.get("noise"), f"{w}.noise", "slip odom_drift odom_scale")
    # relative standard deviations: 1 is already 100 % of the speed
    rs.slip_noise = ctx.number(noise, "slip", f"{w}.noise", 0.0, nonneg=True, at_most=1)
    rs.odom_noise = ctx.number(noise, "odom_drift", f"{w}.noise", 0.0, nonneg=True, at_most=1)
    if "odom_scale" in noise:
        k = ctx.vector(noise["odom_scale"], 3, f"{w}.noise.odom_scale")
        if not all(0.5 <= v <= 1.5 for v in k):
            raise ctx.err(f"{w}.noise.odom_scale", f"each factor must be in 0.5..1.5, got {k}")
        rs.odom_scale = (k[0], k[1], k[2])
    lim = ctx.mapping(s.get("limits"), f"{w}.limits", " ".join(sorted(LIMIT_NAMES)))
    rs.limits = {
        str(k): ctx.number(lim, str(k), f"{w}.limits", positive=True, at_most=MAX_SPEED)
        for k in lim
    }
    try:
        ROBOT_MODELS[rs.type].with_limits(rs.limits)
    except MarkerServoError as exc:
        raise ctx.err(f"{w}.limits", str(exc)) from None
    if s.get("color") is not None:
        rs.color = ctx.color(s.get("color"), f"{w}.color", (60, 60, 60))
    return rs


def _marker_entries(
    ctx: _Ctx, raw_markers: Any, object_markers: list[tuple[str, Any, str]]
) -> list[tuple[str, Any, str | None]]:
    """(where, raw marker, object name or None) of ``markers:`` then of every object's."""
    if not isinstance(raw_markers, list):
        raise ctx.err("markers", "expected a list of markers")
    entries: list[tuple[str, Any, str | None]] = [
        (f"markers[{i}]", m, None) for i, m in enumerate(raw_markers)
    ]
    for oname, lst, w in object_markers:
        if not isinstance(lst, list):
            raise ctx.err(f"{w}.markers", "expected a list of markers")
        entries += [(f"{w}.markers[{i}]", m, oname) for i, m in enumerate(lst)]
        if len(entries) > MAX_MARKERS:
            break
    if len(entries) > MAX_MARKERS:  # before any is read: a list of 20,000 is refused at once
        raise ctx.err("markers", f"more than {MAX_MARKERS} markers (objects' included)")
    return entries


def _camera(
    ctx: _Ctx, scene: Scene, name: str, s: dict[str, Any], robot_names: set[str]
) -> CameraSpec:
    """One entry of ``cameras:``: robot, intrinsics, pose (or the robot type's), timing, effects."""
    w = f"cameras.{name}"
    robot = s.get("robot")
    if robot is not None:
        robot = ctx.ref(robot, f"{w}.robot", robot_names, "robot")
    model = _camera_model(ctx, s.get("intrinsics"), f"{w}.intrinsics")
    model = CameraModel(model.K, model.dist, model.width, model.height, model.model, name)
    default = None if robot is None or "mount" in s else _robot_spec(scene, str(robot)).camera
    return CameraSpec(
        name=name,
        model=model,
        pose=(
            _camera_pose(ctx, s, w, robot is not None) if default is None else default.T_base_cam()
        ),
        robot=None if robot is None else str(robot),
        fps=ctx.number(s, "fps", w, 30.0, at_least=MIN_FPS, at_most=MAX_FPS),
        latency=ctx.number(s, "latency", w, 0.0, nonneg=True, at_most=MAX_LATENCY),
        effects=_effects(ctx, s.get("effects"), f"{w}.effects"),
    )


def validate(
    data: Mapping[str, Any], source: str = "<scene>", base_dir: Path | None = None
) -> Scene:
    """Turn a scene mapping (parsed YAML) into a checked ``Scene``."""
    ctx = _Ctx(source, base_dir)
    _check_top_keys(ctx, data)
    scene = Scene(name=ctx.text(data.get("name"), "name", Path(source).stem), source=source)
    ctx.text(data.get("description"), "description", "")
    scene.physics_hz = ctx.number(
        data, "physics_hz", "scene", 100.0, at_least=MIN_PHYSICS_HZ, at_most=MAX_PHYSICS_HZ
    )
    scene.background_color = ctx.color(data.get("background"), "background", (90, 90, 90))

    fl = ctx.mapping(data.get("floor"), "floor", "color texture extent")
    scene.floor = _floor(ctx, fl)
    if data.get("room") is not None:
        room_walls, room_extent = _room(ctx, data["room"])
        scene.walls += room_walls
        if fl.get("extent") is None:
            scene.floor.extent = room_extent

    for name, s in _named(ctx, data.get("walls"), "walls", "from to height thickness color"):
        scene.walls.append(_wall(ctx, name, s))

    for name, s in _named(ctx, data.get("obstacles"), "obstacles", _BOX_KEYS):
        scene.obstacles.append(_box(ctx, name, s, f"obstacles.{name}", COLORS["red"]))

    object_markers: list[tuple[str, Any, str]] = []
    for name, s in _named(ctx, data.get("objects"), "objects", _BOX_KEYS + " markers"):
        w = f"objects.{name}"
        scene.objects.append(_box(ctx, name, s, w, COLORS["wood"]))
        object_markers.append((name, s.get("markers") or [], w))

    for name, s in _named(ctx, data.get("robots"), "robots", _ROBOT_KEYS, MAX_ROBOTS):
        scene.robots.append(_robot(ctx, name, s))
        if ctx.flag(s, "controlled", f"robots.{name}", False):
            if scene.controlled is not None:
                raise ctx.err(
                    f"robots.{name}.controlled",
                    f"robots.{scene.controlled} is controlled already; mark one robot",
                )
            scene.controlled = name

    seen: dict[int, str] = {}
    for where, raw, obj in _marker_entries(ctx, data.get("markers") or [], object_markers):
        scene.markers.append(_marker(ctx, scene, raw, where, obj, seen))
    robot_names = {r.name for r in scene.robots}

    for name, s in _named(ctx, data.get("cameras"), "cameras", _CAMERA_KEYS, MAX_CAMERAS):
        scene.cameras.append(_camera(ctx, scene, name, s, robot_names))
    if data.get("controlled") is not None:
        scene.controlled = ctx.ref(data["controlled"], "controlled", robot_names, "robot")
    if data.get("primary_camera") is not None:
        cams = [c.name for c in scene.cameras]
        scene.primary_camera = ctx.ref(data["primary_camera"], "primary_camera", cams, "camera")
    scene.check()
    return scene
