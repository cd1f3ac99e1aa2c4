"""Canonical IBVS scenarios of ViSP and of Corke's RVC3, run with our law (``bench peers``).

* ``visp_ibvs_4pts``: ViSP's ``tutorial-ibvs-4pts`` (free-flying camera, vpServo CURRENT
  interaction matrix, λ = 0.5 or vpAdaptiveGain(4, 0.4, 30), vpSimulatorCamera at 0.04 s).
* ``rvc3_ibvs``: the IBVS example of Corke, "Robotics, Vision and Control" 3rd ed. (Python),
  class ``IBVS`` of machinevision-toolbox: a 800 px, 1000x1000 camera, λ = 0.08 per step,
  exact depth or a fixed depth estimate, stop below 0.5 px.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from markerservo.control.ibvs import (
    AdaptiveGain,
    ConstantGain,
    GainInput,
    ibvs_law,
    interaction_matrix,
)
from markerservo.pose import inv, rot_z, se3

Mat = NDArray[np.float64]


@dataclass
class IbvsScenarioResult:
    name: str
    iterations: int  # control steps until the stop test held (or max_iter)
    converged: bool
    final_error: float  # the quantity of the stop test at the end
    error_history: list[float] = field(default_factory=list)
    final_pose: Mat = field(default_factory=lambda: np.eye(4))  # cMo (ViSP) or wTc (RVC3)
    reference_iterations: int | None = None  # what the peer documents

    def to_dict(self) -> dict[str, object]:
        return {
            "name": self.name,
            "iterations": self.iterations,
            "reference_iterations": self.reference_iterations,
            "converged": self.converged,
            "final_error": self.final_error,
        }


def twist_exp(v: NDArray[np.float64], dt: float) -> Mat:
    """SE(3) exponential of the twist v·dt (v = (vx, vy, vz, wx, wy, wz)).

    ViSP's vpExponentialMap::direct computes the same closed form (Rodrigues for R, the
    left Jacobian for t); scipy's matrix exponential of the 4x4 twist matrix is exact too.
    """
    xi = np.zeros((4, 4))
    w = np.asarray(v[3:], dtype=np.float64) * dt
    xi[:3, :3] = [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]]
    xi[:3, 3] = np.asarray(v[:3], dtype=np.float64) * dt
    return np.asarray(expm(xi), dtype=np.float64)


VISP_TARGET: Mat = np.array(
    [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]
)  # tutorial-ibvs-4pts point[0..3]


def _visp_pose(t: tuple[float, float, float], tu_deg: tuple[float, float, float]) -> Mat:
    """vpHomogeneousMatrix(tx, ty, tz, θux, θuy, θuz): translation + θu rotation vector."""
    R = Rotation.from_rotvec(np.radians(tu_deg)).as_matrix()
    return se3(R, t)


def visp_ibvs_4pts(
    adaptive: bool = False,
    max_iter: int = 2000,
    threshold: float = 1e-4,
    gain_of: GainInput = "velocity",
) -> IbvsScenarioResult:
    """ViSP tutorial-ibvs-4pts with our law; stop when ‖s - s*‖² < ``threshold``.

    ViSP documents 191 iterations with λ = 0.5 and 91 with vpAdaptiveGain(4, 0.4, 30).
    The camera is moved as vpSimulatorCamera does: wMc ← wMc · exp(v·dt), i.e.
    cMo ← exp(v·dt)⁻¹ · cMo.
    """
    dt = 0.04
    cdMo = _visp_pose((0.0, 0.0, 0.75), (0.0, 0.0, 0.0))
    cMo = _visp_pose((0.15, -0.1, 1.0), (10.0, -10.0, 50.0))
    s_star, Z_star = _normalized(cdMo, VISP_TARGET)
    gain = AdaptiveGain(4.0, 0.4, 30.0) if adaptive else ConstantGain(0.5)
    history: list[float] = []
    it = 0
    converged = False
    err2 = math.inf
    while it < max_iter:
        s, Z = _normalized(cMo, VISP_TARGET)
        err2 = float(np.sum((s - s_star) ** 2))
        history.append(err2)
        if err2 < threshold:
            converged = True
            break
        out = ibvs_law(s, s_star, Z, Z_star, "current", gain, gain_of)
        cMo = inv(twist_exp(out.twist, dt)) @ cMo
        it += 1
    return IbvsScenarioResult(
        "visp_ibvs_4pts_adaptive" if adaptive else "visp_ibvs_4pts",
        it,
        converged,
        err2,
        history,
        cMo,
        91 if adaptive else 191,
    )


def _normalized(T_cam_obj: NDArray[np.float64], P: NDArray[np.float64]) -> tuple[Mat, Mat]:
    cam = (T_cam_obj[:3, :3] @ P.T).T + T_cam_obj[:3, 3]
    return cam[:, :2] / cam[:, 2:3], np.asarray(cam[:, 2])


# --- Corke RVC3 ------------------------------------------------------------------------------

RVC3_F_PX = 800.0  # CentralCamera.Default: f = 8 mm, 10 µm pixels
RVC3_PP = np.array([500.0, 500.0])
# mkgrid(2, side=0.5, pose=SE3.Tz(3)) in the order of p_d = 200·[[-1,-1,1,1],[-1,1,1,-1]] + pp
RVC3_TARGET: Mat = np.array(
    [[-0.25, -0.25, 3.0], [-0.25, 0.25, 3.0], [0.25, 0.25, 3.0], [0.25, -0.25, 3.0]]
)
RVC3_DESIRED_PX: Mat = RVC3_PP + 200.0 * np.array(
    [[-1.0, -1.0], [-1.0, 1.0], [1.0, 1.0], [1.0, -1.0]]
)
RVC3_REFERENCE_STEPS: dict[str, int] = {"exact": 85, "1.0": 108, "10.0": 71}


def _trnorm(T: NDArray[np.float64]) -> Mat:
    """spatialmath's trnorm: re-orthonormalise R keeping the approach (z) axis."""
    o, a = T[:3, 1], T[:3, 2]
    n = np.cross(o, a)
    o = np.cross(a, n)
    R = np.column_stack([n / np.linalg.norm(n), o / np.linalg.norm(o), a / np.linalg.norm(a)])
    return se3(R, T[:3, 3])


def _delta(d: NDArray[np.float64]) -> Mat:
    """spatialmath's SE3.Delta(d): the first-order transform I + [[ω]×, v], re-orthonormalised.

    Written here (spatialmath is not a dependency) because RVC3's step count depends on it.
    """
    T = np.eye(4)
    w = d[3:]
    T[:3, :3] += [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]]
    T[:3, 3] = d[:3]
    return _trnorm(T)


def rvc3_ibvs(
    depth: str | float = "exact", lam: float = 0.08, max_iter: int = 500, eterm: float = 0.5
) -> IbvsScenarioResult:
    """RVC3 IBVS: pixel features, J = visjac_p(uv, Z), v = -λ J⁺ e, pose ← pose · Δ(v).

    ``depth`` is "exact" (Z of each point from the simulation) or a fixed estimate (m).
    RVC3 reports 85 steps with exact depth, 108 with Z = 1 and 71 with Z = 10; a step is
    counted when it is executed, and the run ends on the step where ‖e‖ < 0.5 px.
    """
    wTc = se3(None, [1.0, 1.0, -3.0]) @ se3(rot_z(0.6))
    K2 = np.diag([RVC3_F_PX, RVC3_F_PX])
    history: list[float] = []
    converged = False
    steps = 0
    enorm = math.inf
    while steps < max_iter:
        steps += 1
        xy, Z = _normalized(inv(wTc), RVC3_TARGET)
        uv = xy * RVC3_F_PX + RVC3_PP
        e = (uv - RVC3_DESIRED_PX).reshape(-1)  # (u1, v1, u2, v2, ...), Corke's order "F"
        depths = Z if depth == "exact" else np.full(len(Z), float(depth))
        L = interaction_matrix(xy, depths)
        J = np.vstack([K2 @ L[2 * i : 2 * i + 2] for i in range(len(xy))])  # pixel Jacobian
        v = -lam * (np.linalg.pinv(J) @ e)
        wTc = wTc @ _delta(v)
        enorm = float(np.linalg.norm(e))
        history.append(enorm)
        if enorm < eterm:
            converged = True
            break
    key = "exact" if depth == "exact" else str(float(depth))
    return IbvsScenarioResult(
        f"rvc3_ibvs_depth_{key}",
        steps,
        converged,
        enorm,
        history,
        wTc,
        RVC3_REFERENCE_STEPS.get(key),
    )
