"""Markers seen together: choose each marker's IPPE branch, and share the normal of a plane.

A single square has two poses that fit its corners almost equally well when it is small or
seen head-on (the normal mirrored about the line of sight); that is the flip users of every
marker package meet first. One marker cannot tell them apart, but markers on one wall, one
board or one floor can: the right branches agree on a plane, the wrong one points elsewhere.
And where several markers lie on one plane, the mean of their normals is a better normal for
each than its own (a 20 px tag's normal is uncertain by several degrees, its in-plane
rotation by a fraction of one).

Both steps are geometric tests between pairs of markers in one frame; no map, no history:
- choose: of all assignments of branches to the markers (exhaustively up to 8 ambiguous
  markers), the one with the highest reprojection log-likelihood (corner noise
  ``corner_sigma_px``) plus, for every pair of markers it puts on one plane, a bonus of up
  to 1 (a Gaussian in the angle between their normals and in the off-plane distance over
  their separation). A clear fit keeps its branch; a near tie goes to the other markers;
- share: each marker's normal becomes the mean normal of the markers coplanar with it, the
  tolerance shrinking with the markers' size in the image (``normal_tolerance_deg_px / side``,
  clipped to [3°, 15°]) so that two large, well-measured markers on surfaces a few degrees
  apart are left apart.
Measured on the real hallway photos (``bench real``); see docs/benchmarks.md.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.pose import MarkerPose, se3

Mat = NDArray[np.float64]


@dataclass(frozen=True)
class CoplanarConfig:
    """Tolerances of the two steps (``enabled=False`` keeps every marker's own best fit)."""

    enabled: bool = True
    corner_sigma_px: float = 0.5  # corner noise of the reprojection likelihood
    plane_angle_deg: float = 8.0  # scale of the normals' disagreement for "one plane"
    plane_offset: float = 0.1  # scale of off-plane distance / separation
    share_normals: bool = True
    normal_tolerance_deg_px: float = 300.0
    min_tolerance_deg: float = 3.0
    max_tolerance_deg: float = 15.0


def _side_px(pose: MarkerPose) -> float:
    c = pose.detection.corners
    return float(np.mean(np.linalg.norm(c - np.roll(c, 1, axis=0), axis=1)))


def _coplanarity(Ta: Mat, Tb: Mat) -> tuple[float, float]:
    """(angle between the normals in degrees, larger off-plane distance / separation)."""
    na, nb = Ta[:3, 2], Tb[:3, 2]
    angle = math.degrees(math.acos(max(-1.0, min(1.0, float(na @ nb)))))
    d = Tb[:3, 3] - Ta[:3, 3]
    sep = float(np.linalg.norm(d))
    if sep < 1e-9:
        return angle, 0.0
    return angle, max(abs(float(na @ d)), abs(float(nb @ d))) / sep


def _branches(pose: MarkerPose) -> list[Mat]:
    return (
        [pose.T_cam_marker] if pose.alternative is None else [pose.T_cam_marker, pose.alternative]
    )


def _choose_branches(poses: Sequence[MarkerPose], cfg: CoplanarConfig) -> list[MarkerPose]:
    """The assignment of IPPE branches that maximises reprojection log-likelihood plus a
    bonus for every pair of markers that the assignment puts on one plane."""
    branches = [_branches(p) for p in poses]
    errors = [(p.reprojection_error_px, p.alternative_error_px) for p in poses]
    n = len(poses)
    # log-likelihood of each branch from its corner residuals (4 corners, sigma px)
    loglik = [
        [-4.0 * errors[i][k] ** 2 / (2.0 * cfg.corner_sigma_px**2) for k in range(len(b))]
        for i, b in enumerate(branches)
    ]
    bonus: dict[tuple[int, int, int, int], float] = {}
    for i, j in itertools.combinations(range(n), 2):
        for a, Ta in enumerate(branches[i]):
            for b, Tb in enumerate(branches[j]):
                angle, off = _coplanarity(Ta, Tb)
                bonus[i, a, j, b] = math.exp(
                    -0.5 * (angle / cfg.plane_angle_deg) ** 2 - 0.5 * (off / cfg.plane_offset) ** 2
                )

    def value(assign: Sequence[int]) -> float:
        v = sum(loglik[i][a] for i, a in enumerate(assign))
        return v + sum(
            bonus[i, assign[i], j, assign[j]] for i, j in itertools.combinations(range(n), 2)
        )

    choices = [range(len(b)) for b in branches]
    if math.prod(len(c) for c in choices) <= 256:
        best = max(itertools.product(*choices), key=value)
    else:  # many ambiguous markers: coordinate ascent from the best fits
        cur = [0] * n
        for _ in range(5):
            changed = False
            for i in range(n):
                for k in choices[i]:
                    trial = [*cur[:i], k, *cur[i + 1 :]]
                    if value(trial) > value(cur) + 1e-12:
                        cur, changed = trial, True
            if not changed:
                break
        best = tuple(cur)
    out = list(poses)
    for i, k in enumerate(best):
        p = poses[i]
        if k == 1 and p.alternative is not None:
            out[i] = replace(
                p,
                T_cam_marker=p.alternative,
                reprojection_error_px=p.alternative_error_px,
                alternative=p.T_cam_marker,
                alternative_error_px=p.reprojection_error_px,
                choice="coplanar",
            )
    return out


def _rotate_normal_to(R: Mat, n: Mat) -> Mat:
    """The smallest rotation that turns R's z axis (the marker normal) onto n, applied to R."""
    m = R[:, 2]
    axis = np.cross(m, n)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        return R
    rvec = axis / s * math.atan2(s, float(m @ n))
    Rn, _ = cv2.Rodrigues(rvec)
    return np.asarray(Rn @ R)


def _share(poses: Sequence[MarkerPose], cfg: CoplanarConfig) -> list[MarkerPose]:
    sides = [_side_px(p) for p in poses]
    out = list(poses)
    for i, p in enumerate(poses):
        group = [i]
        for j, q in enumerate(poses):
            if j == i:
                continue
            tol = cfg.normal_tolerance_deg_px / max(min(sides[i], sides[j]), 1.0)
            tol = min(max(tol, cfg.min_tolerance_deg), cfg.max_tolerance_deg)
            angle, off = _coplanarity(p.T_cam_marker, q.T_cam_marker)
            if angle < tol and off < math.radians(tol) + 0.01:
                group.append(j)
        if len(group) < 2:
            continue
        n = np.sum([poses[j].T_cam_marker[:3, 2] for j in group], axis=0)
        n = n / np.linalg.norm(n)
        T = se3(_rotate_normal_to(p.T_cam_marker[:3, :3], n), p.T_cam_marker[:3, 3])
        # reprojection_error_px stays the branch's own fit: it and alternative_error_px are
        # the evidence between the two branches (ambiguity, the tracker's flip test)
        out[i] = replace(p, T_cam_marker=T, plane=tuple(sorted(poses[j].id for j in group)))
    return out


def resolve(poses: Sequence[MarkerPose], config: CoplanarConfig | None = None) -> list[MarkerPose]:
    """The poses of one frame with branches chosen and normals shared (see module doc)."""
    cfg = config or CoplanarConfig()
    if not cfg.enabled or len(poses) < 2:
        return list(poses)
    chosen = _choose_branches(poses, cfg)
    return _share(chosen, cfg) if cfg.share_normals else chosen
