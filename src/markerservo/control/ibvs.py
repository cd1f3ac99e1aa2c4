"""Image-based visual servoing on point features, read the way ViSP's vpServo reads:
features, interaction matrix and control law are separate pieces.

Features: the four marker corners in normalised image coordinates s = (x1, y1, ..., x4, y4).
Interaction matrix of one point (Chaumette & Hutchinson, "Visual servo control I", IEEE RAM
2006, eq. (11)), for the camera velocity screw v_c = (v_x, v_y, v_z, ω_x, ω_y, ω_z):

    L = [ -1/Z   0    x/Z   x·y     -(1+x²)   y ]
        [  0   -1/Z   y/Z   1+y²    -x·y     -x ]

Law (C&H eq. (5)/(7)): e = s - s*,  v_c = -λ L̂⁺ e, with L̂ built from the current features,
the desired ones, or the mean of both (ViSP's CURRENT / DESIRED / MEAN); λ constant or
ViSP's vpAdaptiveGain λ(x) = a·exp(-b·x) + c at x = ‖e‖∞.

The law is the general 6-DOF one; ``project_twist`` / ``robot_law`` map it onto what a
mobile base can do (holonomic (vx, vy, ω) or differential drive (v, ω)) through T_base_cam.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from markerservo.errors import MarkerServoError
from markerservo.messages import Command
from markerservo.pose import marker_object_points

Mat = NDArray[np.float64]
InteractionMode = Literal["current", "desired", "mean"]
RobotDofs = Literal["holonomic", "differential", "free"]
GainInput = Literal["velocity", "error"]


def interaction_matrix_point(x: float, y: float, Z: float) -> Mat:
    """2x6 interaction matrix of a normalised image point at depth Z (C&H 2006 eq. (11))."""
    if not (math.isfinite(Z) and Z > 0):
        raise MarkerServoError(f"IBVS needs a positive finite point depth, got Z = {Z}")
    return np.array(
        [
            [-1.0 / Z, 0.0, x / Z, x * y, -(1.0 + x * x), y],
            [0.0, -1.0 / Z, y / Z, 1.0 + y * y, -x * y, -x],
        ]
    )


def interaction_matrix(points: NDArray[Any], depths: NDArray[Any] | Sequence[float] | float) -> Mat:
    """Stacked 2Nx6 interaction matrix of N normalised points (Nx2) at depths (N or scalar)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    Z = np.broadcast_to(np.asarray(depths, dtype=np.float64), (pts.shape[0],))
    if not np.all(np.isfinite(pts)):
        raise MarkerServoError("IBVS features contain NaN or inf")
    return np.vstack(
        [
            interaction_matrix_point(float(x), float(y), float(z))
            for (x, y), z in zip(pts, Z, strict=True)
        ]
    )


def corner_depths(T_cam_marker: NDArray[Any], size: float) -> Mat:
    """Depth Z of each marker corner (TL, TR, BR, BL) from a pose estimate."""
    obj = marker_object_points(size)
    cam = (np.asarray(T_cam_marker)[:3, :3] @ obj.T).T + np.asarray(T_cam_marker)[:3, 3]
    return np.asarray(cam[:, 2], dtype=np.float64)


def project_normalized(T_cam_obj: NDArray[Any], points_obj: NDArray[Any]) -> tuple[Mat, Mat]:
    """Normalised coordinates (Nx2) and depths (N) of object points seen from the camera."""
    P = np.asarray(points_obj, dtype=np.float64).reshape(-1, 3)
    cam = (np.asarray(T_cam_obj)[:3, :3] @ P.T).T + np.asarray(T_cam_obj)[:3, 3]
    Z = cam[:, 2]
    return cam[:, :2] / Z[:, None], np.asarray(Z)


@dataclass(frozen=True)
class ConstantGain:
    """λ constant (ViSP's vpAdaptiveGain with a single value)."""

    value: float = 0.5

    def __call__(self, error: NDArray[Any]) -> float:
        return self.value


@dataclass(frozen=True)
class AdaptiveGain:
    """ViSP's vpAdaptiveGain: λ(x) = a·exp(-b·x) + c at x = ‖e‖∞, where
    a = λ(0) - λ(∞), b = λ'(0)/a, c = λ(∞). Large gain near convergence, small far away."""

    gain_at_zero: float = 4.0
    gain_at_infinity: float = 0.4
    slope_at_zero: float = 30.0

    def __post_init__(self) -> None:
        if not (self.gain_at_zero > 0 and self.gain_at_infinity > 0 and self.slope_at_zero >= 0):
            raise MarkerServoError(
                "adaptive gain needs λ(0) > 0, λ(∞) > 0 and λ'(0) >= 0, got "
                f"{self.gain_at_zero}, {self.gain_at_infinity}, {self.slope_at_zero}"
            )

    def value(self, x: float) -> float:
        a = self.gain_at_zero - self.gain_at_infinity
        if a == 0.0:
            return self.gain_at_infinity
        b = self.slope_at_zero / a
        return a * math.exp(-b * x) + self.gain_at_infinity

    def __call__(self, error: NDArray[Any]) -> float:
        return self.value(float(np.max(np.abs(error))) if np.size(error) else 0.0)


Gain = ConstantGain | AdaptiveGain


@dataclass(frozen=True)
class IbvsOutput:
    twist: Mat  # camera velocity screw (vx, vy, vz, wx, wy, wz) in the camera frame
    error: Mat  # e = s - s*, flattened (x1, y1, x2, y2, ...)
    L: Mat  # the interaction matrix used
    gain: float

    @property
    def error_norm(self) -> float:
        return float(np.linalg.norm(self.error))


def build_interaction(
    s: NDArray[Any],
    s_star: NDArray[Any],
    Z: NDArray[Any] | Sequence[float] | float,
    Z_star: NDArray[Any] | Sequence[float] | float | None = None,
    mode: InteractionMode = "current",
) -> Mat:
    """L̂ from the current features (with Z), the desired ones (with Z*), or their mean."""
    if mode == "current":
        return interaction_matrix(s, Z)
    zs = Z if Z_star is None else Z_star
    Ld = interaction_matrix(s_star, zs)
    if mode == "desired":
        return Ld
    if mode == "mean":
        return 0.5 * (interaction_matrix(s, Z) + Ld)
    raise MarkerServoError(
        f"unknown interaction matrix mode {mode!r}; use current, desired or mean"
    )


def ibvs_law(
    s: NDArray[Any],
    s_star: NDArray[Any],
    Z: NDArray[Any] | Sequence[float] | float,
    Z_star: NDArray[Any] | Sequence[float] | float | None = None,
    mode: InteractionMode = "current",
    gain: Gain | float = 0.5,
    gain_of: GainInput = "velocity",
) -> IbvsOutput:
    """v_c = -λ L̂⁺ (s - s*) (C&H 2006 eq. (5)); s, s* are Nx2 normalised points.

    An adaptive λ is evaluated, as in ViSP's vpServo::computeControlLaw
    (``e = -lambda(e1) * e1`` with ``e1 = J1⁺ error``), at the infinity norm of the
    un-scaled velocity L̂⁺e (``gain_of="velocity"``); ``gain_of="error"`` evaluates it at
    ‖s - s*‖∞ instead.
    """
    s_arr = np.asarray(s, dtype=np.float64).reshape(-1, 2)
    sd = np.asarray(s_star, dtype=np.float64).reshape(-1, 2)
    if s_arr.shape != sd.shape:
        raise MarkerServoError(f"IBVS: {len(s_arr)} current features but {len(sd)} desired ones")
    L = build_interaction(s_arr, sd, Z, Z_star, mode)
    e = (s_arr - sd).reshape(-1)
    g = ConstantGain(float(gain)) if isinstance(gain, int | float) else gain
    e1 = np.linalg.pinv(L) @ e
    lam = g(e1 if gain_of == "velocity" else e)
    v = -lam * e1
    return IbvsOutput(np.asarray(v, dtype=np.float64), e, L, lam)


# --- projection onto a mobile base's degrees of freedom -------------------------------------


def _skew(t: NDArray[Any]) -> Mat:
    return np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])


def adjoint(T_a_b: NDArray[Any]) -> Mat:
    """6x6 adjoint mapping a twist (v, ω) expressed in frame b to frame a."""
    R, t = np.asarray(T_a_b)[:3, :3], np.asarray(T_a_b)[:3, 3]
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[:3, 3:] = _skew(t) @ R
    A[3:, 3:] = R
    return A


def base_jacobian(dofs: RobotDofs) -> Mat:
    """Base twist (v, ω in base_link) per unit robot input: (vx, vy, ωz) or (v, ωz)."""
    if dofs == "holonomic":
        J = np.zeros((6, 3))
        J[0, 0] = J[1, 1] = J[5, 2] = 1.0
        return J
    if dofs == "differential":
        J = np.zeros((6, 2))
        J[0, 0] = J[5, 1] = 1.0
        return J
    if dofs == "free":
        return np.eye(6)
    raise MarkerServoError(
        f"unknown robot degrees of freedom {dofs!r}; use holonomic or differential"
    )


def camera_jacobian(T_base_cam: NDArray[Any], dofs: RobotDofs) -> Mat:
    """Camera twist (in the camera frame) per unit robot input: cVb · J_base."""
    T_cam_base = np.linalg.inv(np.asarray(T_base_cam, dtype=np.float64))
    return adjoint(T_cam_base) @ base_jacobian(dofs)


def _to_command(u: NDArray[Any], dofs: RobotDofs) -> Command:
    if dofs == "holonomic":
        return Command(float(u[0]), float(u[1]), float(u[2]))
    if dofs == "differential":
        return Command(float(u[0]), 0.0, float(u[1]))
    raise MarkerServoError("a free-flying camera has no mobile-base command")


def project_twist(v_cam: NDArray[Any], T_base_cam: NDArray[Any], dofs: RobotDofs) -> Command:
    """Robot input whose camera twist is closest (least squares) to the 6-DOF ``v_cam``."""
    A = camera_jacobian(T_base_cam, dofs)
    u = np.linalg.pinv(A) @ np.asarray(v_cam, dtype=np.float64).reshape(6)
    return _to_command(u, dofs)


def robot_law(
    s: NDArray[Any],
    s_star: NDArray[Any],
    Z: NDArray[Any] | Sequence[float] | float,
    T_base_cam: NDArray[Any],
    dofs: RobotDofs,
    Z_star: NDArray[Any] | Sequence[float] | float | None = None,
    mode: InteractionMode = "current",
    gain: Gain | float = 0.5,
    gain_of: GainInput = "velocity",
) -> tuple[Command, IbvsOutput]:
    """IBVS through the robot's own Jacobian, u = -λ (L̂ · cVb · J)⁺ e (ViSP's L cVe eJe):
    the feature error is minimised with the DOF the base actually has."""
    out = ibvs_law(s, s_star, Z, Z_star, mode, gain)
    Jt = out.L @ camera_jacobian(T_base_cam, dofs)
    e1 = np.linalg.pinv(Jt) @ out.error
    g = ConstantGain(float(gain)) if isinstance(gain, int | float) else gain
    u = -g(e1 if gain_of == "velocity" else out.error) * e1
    return _to_command(u, dofs), out


# --- marker corners as the four point features --------------------------------------------


def desired_marker_features(size: float, T_cam_marker_desired: NDArray[Any]) -> tuple[Mat, Mat]:
    """s* (4x2 normalised TL, TR, BR, BL) and Z* of a marker seen from the desired pose."""
    return project_normalized(T_cam_marker_desired, marker_object_points(size))


def marker_ibvs_command(
    marker: Any,
    s_star: NDArray[Any],
    Z_star: NDArray[Any] | Sequence[float] | float,
    T_base_cam: NDArray[Any],
    dofs: RobotDofs,
    depth: Literal["pose", "desired"] = "pose",
    mode: InteractionMode = "current",
    gain: Gain | float = 0.5,
) -> tuple[Command, IbvsOutput]:
    """IBVS on a ``MarkerObservation``'s corners (``corners_normalized``), depth from its pose
    estimate (``depth="pose"``) or the desired depth Z* for every point (``"desired"``)."""
    s = np.asarray(marker.corners_normalized, dtype=np.float64).reshape(4, 2)
    zs = np.broadcast_to(np.asarray(Z_star, dtype=np.float64), (4,))
    Z = corner_depths(marker.T_cam_marker, float(marker.size)) if depth == "pose" else zs
    return robot_law(s, s_star, Z, T_base_cam, dofs, Z_star=zs, mode=mode, gain=gain)
