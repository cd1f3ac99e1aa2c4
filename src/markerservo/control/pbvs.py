"""Position-based visual servoing (seed 001): bring the camera, or a tool frame rigidly
attached to it (the gripper, through a fixed T_cam_tool), to a goal pose given relative to
the marker.

Seed 001 §3.1.1 builds the goal as "marker pose · offset · cT_g" with the offset
translation (0, 0.05, 0.32) m in the marker frame. Here the goal is the pose the tool frame
should have in the marker frame, ``T_marker_goal``; ``goal_in_front_of_marker`` builds the
usual one: the tool (optical convention, z forward) ``distance`` in front of the printed face
and looking at it.

6-DOF law (Chaumette & Hutchinson 2006, §4.1, s = (c*t_c, θu)):  v = -λ R^T c*t_c,
ω = -λ θu, which moves the frame along a straight line to the goal.

A mobile base moves in SE(2): the error is the planar displacement (x, y, ψ) of the base,
in base_link, that would put the tool at the goal. Holonomic law (vx, vy, ω) = (λ_t x,
λ_t y, λ_r ψ) is exactly C&H's law restricted to SE(2) (a straight line in the goal frame).
A differential-drive base uses the polar "move to a pose" law (Corke, RVC §4.1.1.4):
ρ, α, β with v = k_ρ ρ, ω = k_α α + k_β β.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from markerservo.errors import MarkerServoError
from markerservo.messages import Command
from markerservo.pose import inv, rot_x, se3, wrap_angle

Mat = NDArray[np.float64]

SEED_001_OFFSET = (0.0, 0.05, 0.32)  # seed 001 §3.1.1, marker frame (m)


def goal_in_front_of_marker(offset: tuple[float, float, float] = SEED_001_OFFSET) -> Mat:
    """T_marker_goal: a frame at ``offset`` (marker frame: x right, y up, z out of the face)
    whose z axis points back into the marker and whose x axis is the marker's x (optical
    convention: a camera there would see the marker upright and centred)."""
    return se3(rot_x(math.pi), offset)


@dataclass(frozen=True)
class PlanarError:
    """Displacement of the base (in base_link) that would bring the tool to the goal."""

    x: float
    y: float
    yaw: float

    @property
    def distance(self) -> float:
        return math.hypot(self.x, self.y)

    def is_finite(self) -> bool:
        return all(math.isfinite(v) for v in (self.x, self.y, self.yaw))


def _forward_yaw(R: NDArray[Any]) -> float:
    """Heading in the ground plane of a frame's z axis (the optical / tool forward axis).

    A frame looking straight down (a goal above a marker lying flat) has no such heading;
    its image-up axis (-y) is then the direction it would drive towards.
    """
    Rm = np.asarray(R)
    z = Rm[:, 2]
    if math.hypot(float(z[0]), float(z[1])) > 1e-6:
        return math.atan2(float(z[1]), float(z[0]))
    up = -Rm[:, 1]
    if math.hypot(float(up[0]), float(up[1])) > 1e-6:
        return math.atan2(float(up[1]), float(up[0]))
    raise MarkerServoError("the tool or goal frame is degenerate; no planar heading")


def planar_error(
    T_base_cam: NDArray[Any],
    T_cam_marker: NDArray[Any],
    T_marker_goal: NDArray[Any],
    T_cam_tool: NDArray[Any] | None = None,
) -> PlanarError:
    """SE(2) error for a mobile base: rotate by ψ then translate by (x, y) and the tool's
    ground-plane position and forward heading equal the goal's (heights are not reachable).
    """
    Tbc = np.asarray(T_base_cam, dtype=np.float64)
    Tct = np.eye(4) if T_cam_tool is None else np.asarray(T_cam_tool, dtype=np.float64)
    T_base_goal = Tbc @ np.asarray(T_cam_marker, dtype=np.float64) @ np.asarray(T_marker_goal)
    T_base_tool = Tbc @ Tct
    if not (np.all(np.isfinite(T_base_goal)) and np.all(np.isfinite(T_base_tool))):
        raise MarkerServoError("PBVS got a non-finite pose")
    psi = wrap_angle(_forward_yaw(T_base_goal[:3, :3]) - _forward_yaw(T_base_tool[:3, :3]))
    c, s = math.cos(psi), math.sin(psi)
    tx, ty = float(T_base_tool[0, 3]), float(T_base_tool[1, 3])
    gx, gy = float(T_base_goal[0, 3]), float(T_base_goal[1, 3])
    return PlanarError(gx - (c * tx - s * ty), gy - (s * tx + c * ty), psi)


@dataclass(frozen=True)
class PbvsParams:
    """Gains of the planar PBVS laws and an optional speed bound that keeps the direction.

    ``lambda_t`` / ``lambda_r`` (1/s): holonomic gains; 0.5 1/s reaches the goal in ~6 s
    from 0.5 m without saturating the RoboMaster servo limits. ``k_rho, k_alpha, k_beta``:
    Corke's differential-drive gains (stable for k_ρ > 0, k_β < 0, k_α > k_ρ).
    """

    lambda_t: float = 0.5
    lambda_r: float = 0.8
    k_rho: float = 0.5
    k_alpha: float = 1.5
    k_beta: float = -0.6
    v_max: float = math.inf  # scale (vx, vy) together so the path stays straight
    w_max: float = math.inf
    allow_reverse: bool = True  # differential drive may back onto a goal behind it

    def __post_init__(self) -> None:
        if not (self.lambda_t >= 0 and self.lambda_r >= 0 and self.k_rho >= 0):
            raise MarkerServoError("PBVS gains must be >= 0")
        if not (self.v_max > 0 and self.w_max > 0):
            raise MarkerServoError("PBVS speed bounds must be > 0 (inf = none)")


def _bound(cmd: Command, p: PbvsParams) -> Command:
    sp = math.hypot(cmd.v, cmd.vy)
    k = 1.0 if sp <= p.v_max else p.v_max / sp
    w = max(-p.w_max, min(p.w_max, cmd.w))
    return Command(cmd.v * k, cmd.vy * k, w, cmd.gripper)


def holonomic_command(err: PlanarError, params: PbvsParams | None = None) -> Command:
    """(vx, vy, ω) = (λ_t x, λ_t y, λ_r ψ): C&H's PBVS restricted to SE(2)."""
    p = params or PbvsParams()
    if not err.is_finite():
        raise MarkerServoError("PBVS got a non-finite error")
    return _bound(Command(p.lambda_t * err.x, p.lambda_t * err.y, p.lambda_r * err.yaw), p)


def differential_command(err: PlanarError, params: PbvsParams | None = None) -> Command:
    """Corke's move-to-pose law on the goal (x, y, ψ) in base_link.

    ρ = ‖(x, y)‖, α = atan2(y, x) (bearing of the goal), β = ψ - α (goal heading seen from
    the line of sight), v = k_ρ ρ, ω = k_α α + k_β β. A goal behind the robot is reached
    backwards when ``allow_reverse`` (α then measured from the rear).
    """
    p = params or PbvsParams()
    if not err.is_finite():
        raise MarkerServoError("PBVS got a non-finite error")
    rho = err.distance
    if rho < 1e-9:
        return _bound(Command(0.0, 0.0, p.lambda_r * err.yaw), p)
    alpha = math.atan2(err.y, err.x)
    sign = 1.0
    if p.allow_reverse and abs(alpha) > math.pi / 2:
        sign = -1.0
        alpha = wrap_angle(alpha + math.pi)
    # Corke's β = -θ - α in the goal-centred frame; the robot heading there is θ = -ψ.
    # Driving backwards is driving forwards with the robot frame turned by π: α gains π,
    # ψ is unchanged, v changes sign.
    beta = wrap_angle(err.yaw - alpha)
    w = p.k_alpha * alpha + p.k_beta * beta
    return _bound(Command(sign * p.k_rho * rho, 0.0, w), p)


def pbvs_twist(T_goal_cam: NDArray[Any], lam: float = 0.5) -> Mat:
    """6-DOF PBVS (C&H 2006 §4.1, s = (c*t_c, θu)): v = -λ R^T t, ω = -λ θu, with
    T_goal_cam = (R, t) the current camera (or tool) pose in the goal frame. The screw is in
    the current frame; ``markerservo.control.ibvs.project_twist`` maps it to a base."""
    T = np.asarray(T_goal_cam, dtype=np.float64)
    R, t = T[:3, :3], T[:3, 3]
    tu = Rotation.from_matrix(R).as_rotvec()
    return np.concatenate([-lam * (R.T @ t), -lam * tu])


def goal_to_cam(
    T_cam_marker: NDArray[Any], T_marker_goal: NDArray[Any], T_cam_tool: NDArray[Any] | None = None
) -> Mat:
    """T_goal_tool: the current tool pose seen from the goal frame (input of pbvs_twist)."""
    Tct = np.eye(4) if T_cam_tool is None else np.asarray(T_cam_tool, dtype=np.float64)
    return np.asarray(inv(np.asarray(T_cam_marker) @ np.asarray(T_marker_goal)) @ Tct)
