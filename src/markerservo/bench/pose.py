"""``bench pose``: pose error vs distance (0.3-4 m) and viewing angle (0-75°) for
IPPE-square (``markerservo.pose.estimate_pose``) on OpenCV's cornerSubPix corners
(``refine_edges=False``) and on the Detector's default edge-fit corners, OpenCV's
iterative PnP on the cornerSubPix corners, and
AprilTag 3's own pose (pupil-apriltags, its own detection), on rendered
tag36h11 markers (0.1 m) with sensor noise (σ = 3 grey levels).

Flips (the planar ambiguity): IPPE returns two solutions per frame; of these the one
farther from the truth is the mirror branch. An estimate (any method's) is a flip when it
is nearer the mirror than the truth, counted only where the two branches differ by > 10°.
Each (distance, angle) cell is a sequence of noisy frames (the pose jittered by ~1° and
~1 % per frame, as a hand-held or vibrating view) also fed to ``MarkerTracker``, whose
branch choice from the reprojection errors of the recent frames is "our disambiguation";
its flip rate is reported beside the single-frame one.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from markerservo.bench.apriltag3 import detector as apriltag3_detector
from markerservo.bench.common import (
    facing_pose,
    nanmedian,
    orientation_error,
    position_error,
    render,
    robot_camera,
)
from markerservo.bench.results import SuiteOutput, Table, new_figure, save_figure
from markerservo.markers import Detector
from markerservo.messages import Observation
from markerservo.perception import to_observation
from markerservo.pose import estimate_pose, from_rvec_tvec, marker_object_points
from markerservo.sim.render import Effects
from markerservo.tracking import MarkerTracker, TrackerParams

DICT = "DICT_APRILTAG_36h11"
SIZE = 0.1
FLIP_DEG = 30.0  # without a mirror reference: this far off is a flip
BRANCH_DEG = 10.0
# pupil-apriltags' tag frame vs OpenCV's marker frame (x right, y up, z out of the face):
# a half turn about y, found on rendered tags (residual 0.2°).
AT3_TO_OPENCV = np.diag([-1.0, 1.0, -1.0])


def run(quick: bool, out: Path) -> SuiteOutput:
    cv2.setNumThreads(1)
    dists = [0.5, 2.0] if quick else [0.3, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0]
    angles = [0.0, 45.0] if quick else [0.0, 15.0, 30.0, 45.0, 60.0, 75.0]
    n = 4 if quick else 30
    cam = robot_camera()
    det = Detector(DICT, refine_edges=False, small_markers=None)  # OpenCV's cornerSubPix
    det_refined = Detector(DICT)  # the default: corners fitted to the edges
    notes: list[str] = []
    at3 = apriltag3_detector(families="tag36h11", nthreads=1)
    if at3 is None:
        notes.append("pupil-apriltags not installed: AprilTag 3 pose skipped")
    fx = Effects(noise_sigma=3.0)
    methods = ("ippe", "iterative", "apriltag3", "ippe_refined")
    cells: list[dict[str, Any]] = []
    for di, d in enumerate(dists):
        for ai, a in enumerate(angles):
            rng = np.random.default_rng(1000 * di + ai)
            err: dict[str, dict[str, list[float]]] = {
                k: {"pos": [], "rot": [], "flip": []} for k in (*methods, "ippe_tracked")
            }
            detected = {k: 0 for k in methods}
            trk = MarkerTracker(TrackerParams(smooth=False))
            for k in range(n):
                # slightly off-centre, tilted a little out of the pure yaw; jittered per frame
                T = facing_pose(
                    d * (0.05 + 0.01 * rng.normal()), d * (-0.03 + 0.01 * rng.normal()),
                    d * (1 + 0.01 * rng.normal()), yaw=math.radians(a + rng.normal()),
                    pitch=math.radians(5 + rng.normal()),
                )  # fmt: skip
                img = render(cam, T, 5, SIZE, DICT, fx, rng)
                dets = det.detect(img)
                t = k / 30.0
                mirror = None
                if dets:
                    p = estimate_pose(dets[0], cam, SIZE)
                    mirror = _mirror(p.T_cam_marker, p.alternative, T)
                    _add(err["ippe"], p.T_cam_marker, T, mirror)
                    detected["ippe"] += 1
                    detected["iterative"] += 1
                    ok, rv, tv = cv2.solvePnP(
                        marker_object_points(SIZE), dets[0].corners, cam.K, cam.dist,
                        flags=cv2.SOLVEPNP_ITERATIVE,
                    )  # fmt: skip
                    if ok:
                        _add(err["iterative"], from_rvec_tvec(rv, tv), T, mirror)
                    m = to_observation(p, cam, np.eye(4), t)
                    o = trk.update(Observation(t, (m,), None, cam, np.eye(4)))
                    if o.markers:
                        _add(err["ippe_tracked"], o.markers[0].T_cam_marker, T, mirror)
                else:
                    trk.update(Observation(t, (), None, cam, np.eye(4)))
                rdets = det_refined.detect(img)
                if rdets:
                    detected["ippe_refined"] += 1
                    pr = estimate_pose(rdets[0], cam, SIZE)
                    _add(err["ippe_refined"], pr.T_cam_marker, T, mirror)
                if at3 is not None:
                    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
                    r = at3.detect(gray, True, (cam.fx, cam.fy, cam.cx, cam.cy), SIZE)
                    if r:
                        detected["apriltag3"] += 1
                        Ta = np.eye(4)
                        Ta[:3, :3] = np.asarray(r[0].pose_R) @ AT3_TO_OPENCV
                        Ta[:3, 3] = np.asarray(r[0].pose_t).ravel()
                        _add(err["apriltag3"], Ta, T, mirror)
            cell: dict[str, Any] = {"distance_m": d, "angle_deg": a, "frames": n}
            for meth, e in err.items():
                rot = np.degrees(e["rot"]) if e["rot"] else np.array([])
                flips = np.asarray(e["flip"], dtype=bool)
                cell[meth] = {
                    "detection_rate": detected.get(meth, detected["ippe"]) / n,
                    "median_position_error_m": nanmedian(e["pos"]),
                    "median_orientation_error_deg": nanmedian(
                        [float(x) for x, f in zip(rot, flips, strict=True) if not f]
                    ),
                    "flip_rate": float(np.mean(flips)) if flips.size else math.nan,
                }
            cells.append(cell)
    data: dict[str, Any] = {"cells": cells, "marker_size_m": SIZE, "noise_sigma": 3.0}
    data["summary"] = _summary(cells)
    tables = [_table(cells, dists, angles)]
    return SuiteOutput(data, tables, [_plot(cells, dists, angles, out)], notes)


def _mirror(best: np.ndarray, alt: np.ndarray | None, T_true: np.ndarray) -> np.ndarray | None:
    """IPPE's branch farther from the truth, when the two branches really differ."""
    if alt is None or orientation_error(best, alt) < math.radians(BRANCH_DEG):
        return None
    return alt if orientation_error(alt, T_true) > orientation_error(best, T_true) else best


def _add(
    e: dict[str, list[float]], T_est: np.ndarray, T_true: np.ndarray, mirror: np.ndarray | None
) -> None:
    rot = orientation_error(T_est, T_true)
    e["pos"].append(position_error(T_est, T_true))
    e["rot"].append(rot)
    if mirror is None:  # no material ambiguity this frame (or no IPPE reference)
        flip = rot > math.radians(FLIP_DEG) and rot > 2 * math.radians(BRANCH_DEG)
    else:
        flip = orientation_error(T_est, mirror) < rot
    e["flip"].append(float(flip))


def _summary(cells: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k in ("ippe", "iterative", "apriltag3", "ippe_tracked", "ippe_refined"):
        fl = [c[k]["flip_rate"] for c in cells if math.isfinite(c[k]["flip_rate"])]
        out[f"{k}_mean_flip_rate"] = float(np.mean(fl)) if fl else math.nan
        pe = [c[k]["median_position_error_m"] for c in cells]
        out[f"{k}_median_position_error_m"] = nanmedian(pe)
    return out


def _table(cells: list[dict[str, Any]], dists: list[float], angles: list[float]) -> Table:
    t = Table(
        "pose: median position error (mm) / flip rate, per distance and viewing angle",
        ["d (m)", "angle (°)", "IPPE", "IPPE edge-fit", "iterative PnP", "AprilTag 3",
         "IPPE flips", "tracked flips", "AT3 flips"],
    )  # fmt: skip
    for c in cells:
        t.add(
            c["distance_m"], c["angle_deg"],
            1e3 * c["ippe"]["median_position_error_m"],
            1e3 * c["ippe_refined"]["median_position_error_m"],
            1e3 * c["iterative"]["median_position_error_m"],
            1e3 * c["apriltag3"]["median_position_error_m"],
            c["ippe"]["flip_rate"], c["ippe_tracked"]["flip_rate"], c["apriltag3"]["flip_rate"],
        )  # fmt: skip
    return t


def _grid(cells: list[dict[str, Any]], key: str, field: str, dists: list[float],
          angles: list[float]) -> np.ndarray:  # fmt: skip
    g = np.full((len(angles), len(dists)), np.nan)
    for c in cells:
        g[angles.index(c["angle_deg"]), dists.index(c["distance_m"])] = c[key][field]
    return g


def _plot(cells: list[dict[str, Any]], dists: list[float], angles: list[float], out: Path) -> str:
    fig, axes = new_figure(3, 1, (14.0, 3.8))
    names = {"ippe": "IPPE, cornerSubPix corners", "ippe_refined": "IPPE, edge-fit (default)",
             "iterative": "OpenCV iterative PnP", "apriltag3": "AprilTag 3"}  # fmt: skip
    shown = [0, angles.index(45.0) if 45.0 in angles else len(angles) - 1]
    for ci, (k, name) in enumerate(names.items()):
        g = _grid(cells, k, "median_position_error_m", dists, angles)
        for j, ls in zip(shown, ("-", "--"), strict=True):
            axes[0, 0].semilogy(dists, 1e3 * g[j], ls, marker="o", ms=3, color=f"C{ci}",
                                label=f"{name}, {angles[j]:g}°")  # fmt: skip
        o = _grid(cells, k, "median_orientation_error_deg", dists, angles)
        axes[0, 1].plot(angles, np.nanmedian(o, axis=1), marker="o", ms=3, label=name)
    axes[0, 0].set_xlabel("distance (m)")
    axes[0, 0].set_ylabel("median position error (mm)")
    axes[0, 0].set_title("position error vs distance")
    axes[0, 0].legend(fontsize=7)
    axes[0, 1].set_xlabel("viewing angle (°)")
    axes[0, 1].set_ylabel("orientation error (°), median over distances")
    axes[0, 1].set_title("orientation error (flips excluded)")
    axes[0, 1].legend(fontsize=7)
    ax = axes[0, 2]
    for k, name in (("ippe", "IPPE, single frame"), ("ippe_tracked", "IPPE + tracker"),
                    ("apriltag3", "AprilTag 3")):  # fmt: skip
        f = _grid(cells, k, "flip_rate", dists, angles)
        ax.plot(dists, np.nanmean(f, axis=0), marker="o", ms=3, label=name)
    ax.set_xlabel("distance (m)")
    ax.set_ylabel("flip rate (mean over angles)")
    ax.set_title("flips (nearer IPPE's mirror branch)")
    ax.legend(fontsize=7)
    return save_figure(fig, out, "pose.png")
