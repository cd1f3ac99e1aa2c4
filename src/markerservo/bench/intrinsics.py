"""``bench intrinsics`` (seed 000 question 1): what wrong intrinsics do to the distance.

Markers (5X5_250, 0.1 m) are rendered with the true camera and their pose estimated with a
wrong one. Measured errors are shown beside a first-order pinhole prediction
(seed 000 eq. (1): u = f_x X/Z + c_x, so the image size of the marker is s ≈ f S / Z):

* focal length scaled by (1 + e) (f_x and f_y together): Ẑ = Z (1 + e), Δd/d = e;
* f_x alone: the image is stretched in x only. IPPE explains an anisotropic square as a
  tilted one, and tilt can only shorten a side, so the depth follows the longer image side:
  with the marker turned by ψ, Δd/d = 1 / max(1, cos ψ / (1 + e)) − 1 (≈ e for e < 0,
  ≈ 0 for e > 0, where the stretch is taken as extra tilt);
* principal point shifted by δ px in c_x: the depth is unchanged to first order, the
  bearing turns by δ / f_x, so the lateral offset (seed eq. (3), y_R = −t_x) is off by
  Z δ / f_x;
* distortion ignored (true lens k1, k2; assumed none): at normalised radius r a small
  marker is shrunk by m_r = 1 + 3k1 r² + 5k2 r⁴ radially and m_t = 1 + k1 r² + k2 r⁴
  tangentially; by the same tilt argument the depth follows the less shrunk (tangential)
  side, Δd/d = 1 / m_t − 1 (the marker's own extent is neglected).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from markerservo.bench.common import facing_pose, render, robot_camera
from markerservo.bench.results import SuiteOutput, Table, new_figure, save_figure
from markerservo.camera import CameraModel
from markerservo.markers import Detector
from markerservo.pose import estimate_pose

SIZE = 0.1
K1, K2 = -0.25, 0.08  # a wide-angle lens with moderate barrel distortion


def _with_K(cam: CameraModel, fx: float, fy: float, cx: float, cy: float) -> CameraModel:
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    return replace(cam, K=K)


def _estimate(det: Detector, img: np.ndarray, cam: CameraModel) -> np.ndarray | None:
    dets = det.detect(img)
    if not dets:
        return None
    return estimate_pose(dets[0], cam, SIZE).T_cam_marker


def run(quick: bool, out: Path) -> SuiteOutput:
    cam = robot_camera()
    det = Detector("DICT_5X5_250")
    dists = [1.0] if quick else [0.5, 1.0, 2.0]
    errs = [-0.2, 0.1] if quick else [-0.2, -0.1, -0.05, 0.05, 0.1, 0.2]
    shifts = [20.0] if quick else [5.0, 10.0, 20.0, 40.0]
    radii = [0.0, 0.4] if quick else [0.0, 0.15, 0.3, 0.4, 0.5]
    focal: list[dict[str, Any]] = []
    pp: list[dict[str, Any]] = []
    dist_rows: list[dict[str, Any]] = []
    yaw = math.radians(10)
    for d in dists:
        T = facing_pose(0.0, 0.0, d, yaw=yaw)
        img = render(cam, T, 7, SIZE)
        T0 = _estimate(det, img, cam)
        d_true = float(np.linalg.norm(T[:3, 3]))
        base = math.nan if T0 is None else float(np.linalg.norm(T0[:3, 3])) / d_true - 1
        for e in errs:
            for which in ("fx_fy", "fx_only"):
                fy = cam.fy * (1 + e) if which == "fx_fy" else cam.fy
                Te = _estimate(det, img, _with_K(cam, cam.fx * (1 + e), fy, cam.cx, cam.cy))
                meas = math.nan if Te is None else float(np.linalg.norm(Te[:3, 3])) / d_true - 1
                pred = e if which == "fx_fy" else 1 / max(1.0, math.cos(yaw) / (1 + e)) - 1
                focal.append({"distance_m": d, "focal_error": e, "which": which,
                              "measured_rel_error": meas, "predicted_rel_error": pred,
                              "baseline_rel_error": base})  # fmt: skip
        for s in shifts:
            Te = _estimate(det, img, _with_K(cam, cam.fx, cam.fy, cam.cx + s, cam.cy))
            lat = math.nan if Te is None else float(Te[0, 3] - T0[0, 3]) if T0 is not None else 0
            meas_d = math.nan if Te is None else float(np.linalg.norm(Te[:3, 3])) / d_true - 1
            pp.append({"distance_m": d, "shift_px": s,
                       "measured_lateral_error_m": abs(lat),
                       "predicted_lateral_error_m": d * s / cam.fx,
                       "measured_rel_distance_error": meas_d})  # fmt: skip
    # distortion: true lens distorted, estimate with the pinhole of the same K
    cam_d = replace(cam, dist=np.array([K1, K2, 0.0, 0.0, 0.0]))
    for d in dists:
        for rad in radii:
            T = facing_pose(rad * d, 0.0, d)
            img = render(cam_d, T, 7, SIZE)
            Tr, Tw = _estimate(det, img, cam_d), _estimate(det, img, cam)
            d_true = float(np.linalg.norm(T[:3, 3]))
            m_t = 1 + K1 * rad**2 + K2 * rad**4
            dist_rows.append({
                "distance_m": d, "normalized_radius": rad,
                "measured_rel_error": math.nan if Tw is None
                else float(np.linalg.norm(Tw[:3, 3])) / d_true - 1,
                "with_distortion_model_rel_error": math.nan if Tr is None
                else float(np.linalg.norm(Tr[:3, 3])) / d_true - 1,
                "predicted_rel_error": 1 / m_t - 1,
            })  # fmt: skip
    data = {"focal": focal, "principal_point": pp, "distortion": dist_rows,
            "distortion_k1_k2": [K1, K2], "marker_size_m": SIZE}  # fmt: skip
    t1 = Table("intrinsics: relative distance error from a wrong focal length (%)",
               ["d (m)", "error in", "f off by", "measured", "predicted", "correct K"])  # fmt: skip
    for r in focal:
        t1.add(r["distance_m"], r["which"], f"{100 * r['focal_error']:+g}%",
               100 * r["measured_rel_error"], 100 * r["predicted_rel_error"],
               100 * r["baseline_rel_error"])  # fmt: skip
    t2 = Table("intrinsics: principal point shifted in c_x",
               ["d (m)", "shift (px)", "lateral err (mm)", "predicted (mm)",
                "distance err (%)"])  # fmt: skip
    for r in pp:
        t2.add(r["distance_m"], r["shift_px"], 1e3 * r["measured_lateral_error_m"],
               1e3 * r["predicted_lateral_error_m"], 100 * r["measured_rel_distance_error"])  # fmt: skip
    t3 = Table(f"intrinsics: lens distortion (k1 {K1}, k2 {K2}) ignored: distance error (%)",
               ["d (m)", "radius (x/z)", "ignored", "predicted", "modelled"])  # fmt: skip
    for r in dist_rows:
        t3.add(r["distance_m"], r["normalized_radius"], 100 * r["measured_rel_error"],
               100 * r["predicted_rel_error"], 100 * r["with_distortion_model_rel_error"])  # fmt: skip
    return SuiteOutput(data, [t1, t2, t3], [_plot(focal, pp, dist_rows, out)])


def _plot(focal: list[dict[str, Any]], pp: list[dict[str, Any]],
          dist_rows: list[dict[str, Any]], out: Path) -> str:  # fmt: skip
    fig, axes = new_figure(3, 1, (14.0, 3.8))
    ax = axes[0, 0]
    d0 = max(r["distance_m"] for r in focal)
    for which, name in (("fx_fy", "f_x and f_y"), ("fx_only", "f_x only")):
        rows = [r for r in focal if r["which"] == which and r["distance_m"] == d0]
        e = [100 * r["focal_error"] for r in rows]
        ax.plot(e, [100 * r["measured_rel_error"] for r in rows], "o", label=f"{name}: measured")
        ax.plot(e, [100 * r["predicted_rel_error"] for r in rows], "-", label=f"{name}: predicted")
    ax.set_xlabel("focal length error (%)")
    ax.set_ylabel("distance error (%)")
    ax.set_title(f"wrong focal length (marker at {d0:g} m)")
    ax.legend(fontsize=7)
    ax = axes[0, 1]
    for d in sorted({r["distance_m"] for r in pp}):
        rows = [r for r in pp if r["distance_m"] == d]
        s = [r["shift_px"] for r in rows]
        (ln,) = ax.plot(s, [1e3 * r["measured_lateral_error_m"] for r in rows], "o",
                        label=f"{d:g} m measured")  # fmt: skip
        ax.plot(s, [1e3 * r["predicted_lateral_error_m"] for r in rows], "-", color=ln.get_color(),
                label=f"{d:g} m predicted Zδ/f")  # fmt: skip
    ax.set_xlabel("principal point shift (px)")
    ax.set_ylabel("lateral offset error (mm)")
    ax.set_title("shifted principal point")
    ax.legend(fontsize=7)
    ax = axes[0, 2]
    for d in sorted({r["distance_m"] for r in dist_rows}):
        rows = [r for r in dist_rows if r["distance_m"] == d]
        x = [r["normalized_radius"] for r in rows]
        (ln,) = ax.plot(x, [100 * r["measured_rel_error"] for r in rows], "o",
                        label=f"{d:g} m, ignored")  # fmt: skip
        ax.plot(x, [100 * r["with_distortion_model_rel_error"] for r in rows], "x",
                color=ln.get_color(), label=f"{d:g} m, modelled")  # fmt: skip
    rr = np.linspace(0, max(r["normalized_radius"] for r in dist_rows), 50)
    mt = 1 + K1 * rr**2 + K2 * rr**4
    ax.plot(rr, 100 * (1 / mt - 1), "k-", label="predicted 1/m_t − 1")
    ax.set_xlabel("marker position, normalised radius x/z")
    ax.set_ylabel("distance error (%)")
    ax.set_title(f"distortion ignored (k1 = {K1}, k2 = {K2})")
    ax.legend(fontsize=7)
    return save_figure(fig, out, "intrinsics.png")
