"""One source for each robot's numbers: limits, footprint, body, mounts, gripper.

``ROBOTS`` maps a robot type (``turtlebot3_burger``, ``robomaster_ep``, ``thymio``) to its
``RobotSpec``; everything else reads from it: ``control.limits.limits_for`` (the Limiter),
the simulator's robot models (``sim.robots.robot_model``: kinematics, firmware limits,
footprints, bodies, gripper) and its scene loader (an onboard camera or a robot's own
marker without a pose gets the type's mount), the behaviours' robot-fact defaults
(``OverheadNavParams`` radius and marker mount, the TurtleBot3 velocity bounds of the
seed controllers, ``PickAndFollowParams`` tool frame) and the planner's
(``OverheadMapper``, ``markerservo plan``). ``limits_for`` and a ``World`` being built
look the registry up each time, so a test may swap an entry (``monkeypatch.setitem(ROBOTS,
...)`` with a ``dataclasses.replace``-d spec) and see it reach a fresh ``World``; the
defaults of parameter dataclasses are read once, at import.

Two sets of velocity limits per robot, on purpose:

* ``firmware``: what the base itself enforces (the simulator's motor model saturates and
  rate-limits every physics tick with these);
* ``limits``: what the servo's ``Limiter`` lets through (``limits_for``). The same as the
  firmware's for the Thymio; the TurtleBot3's velocities are the same, its accelerations
  Nav2's; the RoboMaster's are conservative servo limits well inside the hardware's.

Units SI (m, s, rad); base_link is REP-103 (x forward, y left, z up) on the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from markerservo.errors import MarkerServoError


@dataclass(frozen=True)
class RobotLimits:
    """Velocity (m/s, rad/s) and acceleration (m/s², rad/s²) bounds of a robot base.

    ``vy_max`` is 0 for a differential-drive robot; ``holonomic`` says whether the base can
    move sideways at all (a non-holonomic base always gets ``vy = 0``).
    """

    v_max: float
    vy_max: float
    w_max: float
    a_max: float
    ay_max: float
    alpha_max: float
    holonomic: bool
    name: str = ""

    def __post_init__(self) -> None:
        for field_name in ("v_max", "vy_max", "w_max", "a_max", "ay_max", "alpha_max"):
            val = getattr(self, field_name)
            if not (isinstance(val, int | float) and not math.isnan(val) and val >= 0):
                raise MarkerServoError(
                    f"robot limit {field_name} must be a number >= 0 (inf = unlimited), got {val!r}"
                )


@dataclass(frozen=True)
class RobotFootprint:
    """The floor shape used for collisions and clearance: a circle of ``radius`` (> 0)
    centred on base_link, else a ``length`` x ``width`` rectangle centred on the body
    (``RobotBody.offset`` ahead of base_link)."""

    radius: float = 0.0
    length: float = 0.0
    width: float = 0.0

    @property
    def circular(self) -> bool:
        return self.radius > 0

    @property
    def half_extents(self) -> tuple[float, float]:
        """(half length, half width) of the rectangle; (radius, radius) for a circle."""
        if self.circular:
            return self.radius, self.radius
        return self.length / 2, self.width / 2


@dataclass(frozen=True)
class RobotBody:
    """The body as drawn and as an occluder: ``size`` (length, width, height, m), centred
    ``offset`` m ahead of base_link; ``shape`` an octagonal prism or a box; BGR colour."""

    size: tuple[float, float, float]
    offset: float = 0.0
    shape: Literal["prism", "box"] = "box"
    color: tuple[int, int, int] = (60, 60, 60)


@dataclass(frozen=True)
class CameraMount:
    """The default camera's body frame in base_link: x, y, z (m), roll, pitch, yaw (rad,
    REP-103, pitch > 0 looks down); the optical frame (z forward, x right, y down) follows."""

    x: float
    y: float
    z: float
    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0

    @property
    def pose(self) -> tuple[float, float, float, float, float, float]:
        """x y z roll pitch yaw, the servo node's ``camera_pose`` parameter."""
        return (self.x, self.y, self.z, self.roll, self.pitch, self.yaw)

    def T_base_cam(self) -> NDArray[np.float64]:
        """4x4 T_base_cam of the optical frame: Rz(yaw) Ry(pitch) Rx(roll) R_base_optical."""
        from markerservo.pose import R_BASE_OPTICAL, rot_x, rot_y, rot_z, se3

        R = rot_z(self.yaw) @ rot_y(self.pitch) @ rot_x(self.roll)
        return se3(R @ R_BASE_OPTICAL, [self.x, self.y, self.z])


@dataclass(frozen=True)
class MarkerMount:
    """Where the robot's own marker sits in base_link: its centre (x, y, z) in m; ``flat``
    (face up, marker x axis along ``heading``) or ``upright`` (the face looks along
    ``heading``), radians."""

    x: float
    y: float
    z: float
    kind: Literal["flat", "upright"] = "flat"
    heading: float = 0.0

    @property
    def offset(self) -> tuple[float, float]:
        """The marker centre's (x, y) in base_link (overhead-nav's ``robot_marker_offset``)."""
        return (self.x, self.y)

    @property
    def height(self) -> float:
        """Height of the marker centre above the floor (``robot_marker_height``)."""
        return self.z


@dataclass(frozen=True)
class Gripper:
    """A gripper: the box ahead of base_link that an object's centre must be inside to be
    grasped (``jaw_x`` from-to, +-``jaw_half_width``, ``jaw_z`` from-to, m), the time to
    close or open (s), and the tool frame (centre between the jaws) as a translation in the
    default camera's optical frame (``tool_in_camera``, m: x right, y down, z forward)."""

    jaw_x: tuple[float, float]
    jaw_half_width: float
    jaw_z: tuple[float, float]
    close_time: float
    tool_in_camera: tuple[float, float, float]


@dataclass(frozen=True)
class RobotSpec:
    """Everything known about one robot type (see the module docstring)."""

    type: str
    limits: RobotLimits
    firmware: RobotLimits
    footprint: RobotFootprint
    body: RobotBody
    camera: CameraMount | None = None
    marker: MarkerMount | None = None
    gripper: Gripper | None = None

    @property
    def holonomic(self) -> bool:
        return self.firmware.holonomic

    def camera_mount(self) -> CameraMount:
        """``camera``, or MarkerServoError when this robot has no default camera."""
        if self.camera is None:
            raise MarkerServoError(f"a {self.type} has no default camera mount")
        return self.camera

    def marker_mount(self) -> MarkerMount:
        """``marker``, or MarkerServoError when this robot carries no marker of its own."""
        if self.marker is None:
            raise MarkerServoError(f"a {self.type} has no marker mount")
        return self.marker

    def gripper_spec(self) -> Gripper:
        """``gripper``, or MarkerServoError when this robot has none."""
        if self.gripper is None:
            raise MarkerServoError(f"a {self.type} has no gripper")
        return self.gripper


# --- TurtleBot3 Burger ----------------------------------------------------------------------
# ROBOTIS TurtleBot3 e-Manual, Features > Specifications (Burger): maximum translational
# velocity 0.22 m/s, maximum rotational velocity 2.84 rad/s (162.72 deg/s), size
# 138 x 178 x 192 mm (L x W x H). Seed 002 clamps to the same 0.22 / 2.84.
_TB3_V, _TB3_W = 0.22, 2.84

TURTLEBOT3_BURGER = RobotSpec(
    type="turtlebot3_burger",
    # Servo limits: the e-Manual velocities; accelerations are the TurtleBot3 Nav2
    # controller defaults (turtlebot3_navigation2 burger.yaml: acc_lim_x 2.5,
    # acc_lim_theta 3.2).
    limits=RobotLimits(
        v_max=_TB3_V,
        vy_max=0.0,
        w_max=_TB3_W,
        a_max=2.5,
        ay_max=0.0,
        alpha_max=3.2,
        holonomic=False,
        name="turtlebot3_burger",
    ),
    # Firmware (the simulator's motor model): the e-Manual velocities; the accelerations
    # (1 m/s², 5 rad/s²) are the simulator's own figures, no published number.
    firmware=RobotLimits(
        v_max=_TB3_V,
        vy_max=0.0,
        w_max=_TB3_W,
        a_max=1.0,
        ay_max=0.0,
        alpha_max=5.0,
        holonomic=False,
        name="turtlebot3_burger",
    ),
    # turtlebot3_navigation2 burger.yaml: robot_radius 0.105 m.
    footprint=RobotFootprint(radius=0.105),
    # e-Manual size; the body centre 3.2 cm behind base_link as the Burger's URDF places
    # base_link's collision box (turtlebot3_burger.urdf: origin xyz="-0.032 0 0.070").
    body=RobotBody(size=(0.138, 0.178, 0.192), offset=-0.032, shape="prism", color=(50, 50, 50)),
    # The project's Raspberry Pi camera v2 (62.2 deg) on the Burger: 4 cm ahead of
    # base_link, 10 cm up, level (the chase, search and overhead_arena scenes; the servo
    # node's camera_pose default).
    camera=CameraMount(0.04, 0.0, 0.10),
    # Seed 002's marker 0 lies flat on the top plate, centred over the body (x = the body
    # offset), 1 mm above the 192 mm top so that it is not inside the body; x axis forward.
    marker=MarkerMount(-0.032, 0.0, 0.193, "flat", 0.0),
)

# --- TurtleBot3 Waffle Pi ------------------------------------------------------------------
# ROBOTIS TurtleBot3 e-Manual, Features > Specifications (Waffle Pi): maximum translational
# velocity 0.26 m/s, maximum rotational velocity 1.82 rad/s (104.27 deg/s), size
# 281 x 306 x 141 mm (L x W x H); a Raspberry Pi camera at the front.
_WAFFLE_V, _WAFFLE_W = 0.26, 1.82

TURTLEBOT3_WAFFLE_PI = RobotSpec(
    type="turtlebot3_waffle_pi",
    # turtlebot3_navigation2 waffle_pi.yaml: acc_lim_x 2.5, acc_lim_theta 3.2 (the Burger's)
    limits=RobotLimits(v_max=_WAFFLE_V, vy_max=0.0, w_max=_WAFFLE_W, a_max=2.5, ay_max=0.0,
                       alpha_max=3.2, holonomic=False, name="turtlebot3_waffle_pi"),
    # the simulator's motor model, with the Burger's own (unpublished) accelerations
    firmware=RobotLimits(v_max=_WAFFLE_V, vy_max=0.0, w_max=_WAFFLE_W, a_max=1.0, ay_max=0.0,
                         alpha_max=5.0, holonomic=False, name="turtlebot3_waffle_pi"),
    # turtlebot3_navigation2 waffle_pi.yaml: robot_radius 0.22 m.
    footprint=RobotFootprint(radius=0.22),
    # e-Manual size; the body 6.4 cm behind base_link as turtlebot3_waffle_pi.urdf places
    # its collision box (origin xyz="-0.064 0 0.047").
    body=RobotBody(size=(0.281, 0.306, 0.141), offset=-0.064, shape="prism", color=(50, 50, 50)),
    # turtlebot3_waffle_pi.urdf: camera_joint (0.073, -0.011, 0.084) + camera_rgb_joint
    # (0.003, 0.011, 0.009) = camera_rgb_frame at (0.076, 0, 0.093) in base_link, level.
    camera=CameraMount(0.076, 0.0, 0.093),
)  # fmt: skip

# --- DJI RoboMaster EP ----------------------------------------------------------------------
# DJI RoboMaster EP specs: chassis speed 0-3.5 m/s forward, 0-2.8 m/s sideways, max
# rotational speed 600 deg/s; robot 320 x 240 x 270 mm (L x W x H, infantry form); camera
# 120 deg FOV; robotic arm reach 0.22 m horizontally, 0.15 m vertically; gripper opening
# about 10 cm.
ROBOMASTER_EP = RobotSpec(
    type="robomaster_ep",
    # Servo limits (seed 001): visual servoing near boxes wants far less than the hardware
    # can; a documented choice, not hardware maxima.
    limits=RobotLimits(
        v_max=0.5,
        vy_max=0.5,
        w_max=1.5,
        a_max=1.0,
        ay_max=1.0,
        alpha_max=2.0,
        holonomic=True,
        name="robomaster_ep",
    ),
    # Firmware: DJI's speeds; accelerations (2 m/s², 10 rad/s²) are the simulator's own.
    firmware=RobotLimits(
        v_max=3.5,
        vy_max=2.8,
        w_max=math.radians(600.0),
        a_max=2.0,
        ay_max=2.0,
        alpha_max=10.0,
        holonomic=True,
        name="robomaster_ep",
    ),
    footprint=RobotFootprint(length=0.32, width=0.24),
    body=RobotBody(size=(0.32, 0.24, 0.27), shape="box", color=(45, 45, 45)),
    # The arm camera above the gripper, kept level by the gimbal (seed 001, section 2.4;
    # the robomaster_pick scene).
    camera=CameraMount(0.12, 0.0, 0.22),
    # The gripper with the arm in its default pose: objects are grasped 17-27 cm ahead of
    # base_link, within 4.5 cm of the centre line (a 9 cm opening), up to 45 cm high; the
    # jaws take 0.5 s to close or open (the simulator's figures). Tool frame: 7 cm below
    # and 12 cm ahead of the camera (pick-and-follow's tool_offset).
    gripper=Gripper(
        jaw_x=(0.17, 0.27),
        jaw_half_width=0.045,
        jaw_z=(0.0, 0.45),
        close_time=0.5,
        tool_in_camera=(0.0, 0.07, 0.12),
    ),
)

# --- Thymio II ------------------------------------------------------------------------------
# Thymio II (seed 001's leader robot): 20 cm/s nominal top speed, about 0.14 m/s in
# practice; 110 x 112 x 53 mm. Limits, footprint radius and accelerations are the
# simulator's (it is a scripted path follower there).
_THYMIO_LIMITS = RobotLimits(
    v_max=0.14,
    vy_max=0.0,
    w_max=3.0,
    a_max=0.5,
    ay_max=0.0,
    alpha_max=6.0,
    holonomic=False,
    name="thymio",
)
THYMIO = RobotSpec(
    type="thymio",
    limits=_THYMIO_LIMITS,
    firmware=_THYMIO_LIMITS,
    footprint=RobotFootprint(radius=0.08),
    body=RobotBody(size=(0.11, 0.112, 0.053), shape="box", color=(235, 235, 235)),
    # Seed 001's marker 74 on an upright tile at the Thymio's back, facing the follower,
    # on a mast: centred 0.2 m up, so that a box carried 0.12 m up does not hide its lower
    # edge (the robomaster_pick scene).
    marker=MarkerMount(-0.045, 0.0, 0.2, "upright", math.pi),
)

ROBOTS: dict[str, RobotSpec] = {
    "turtlebot3_burger": TURTLEBOT3_BURGER,
    "turtlebot3_waffle_pi": TURTLEBOT3_WAFFLE_PI,
    "robomaster_ep": ROBOMASTER_EP,
    "thymio": THYMIO,
}

# Other names users type for the same robots ('-', ' ' and case are ignored too).
ALIASES: dict[str, str] = {
    "turtlebot3": "turtlebot3_burger",
    "burger": "turtlebot3_burger",
    "waffle_pi": "turtlebot3_waffle_pi",
    "robomaster": "robomaster_ep",
}


def canonical_type(name: str) -> str | None:
    """The registry key for a robot name ('TurtleBot3', 'robomaster-ep', ...), or None."""
    key = name.strip().lower().replace("-", "_").replace(" ", "_")
    key = ALIASES.get(key, key)
    return key if key in ROBOTS else None


def robot_names() -> list[str]:
    """Every accepted name: the registry's types and their aliases, sorted."""
    return sorted({*ROBOTS, *(a for a, t in ALIASES.items() if t in ROBOTS)})


def robot_spec(name: str) -> RobotSpec:
    """The spec of a robot type by any accepted name; MarkerServoError lists the names."""
    key = canonical_type(name)
    if key is None:
        raise MarkerServoError(
            f"unknown robot type {name!r}; valid types: {', '.join(sorted(ROBOTS))}"
        )
    return ROBOTS[key]
