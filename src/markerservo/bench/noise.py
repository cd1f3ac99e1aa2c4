"""``bench noise`` (seed 000 question 2): how much the estimated distance jitters.

A static marker (5X5_250, turned 10°) is rendered in a run of frames with sensor noise
(σ = 4 grey levels, a typical webcam; the chase scene uses 2) and a fresh draw per frame; the standard
deviation of the estimated distance is measured vs distance, per marker size (at 640x480)
and per resolution (0.1 m marker, the same 62.2° lens), before and after ``MarkerTracker``
(frames at 30 fps). The pinhole model predicts σ_Z ∝ Z² / (f S) (the marker's image size
is f S / Z), so each curve is summarised by the fitted c in σ_Z = c Z².
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from markerservo.bench.common import facing_pose, render, robot_camera
from markerservo.bench.results import SuiteOutput, Table, new_figure, save_figure
from markerservo.markers import Detector
from markerservo.messages import MarkerObservation, Observation
from markerservo.perception import to_observation
from markerservo.pose import estimate_pose
from markerservo.sim.render import Effects
from markerservo.tracking import MarkerTracker

FPS = 30.0
NOISE_SIGMA = 4.0


def series(
    width: int, height: int, size: float, distance: float, n: int, seed: int
) -> dict[str, Any]:
    cam = robot_camera(width, height)
    det = Detector("DICT_5X5_250")
    rng = np.random.default_rng(seed)
    T = facing_pose(0.03 * distance, 0.0, distance, yaw=math.radians(10))
    fx = Effects(noise_sigma=NOISE_SIGMA)
    trk = MarkerTracker()
    raw: list[float] = []
    tracked: list[float] = []
    seen = 0
    for k in range(n):
        img = render(cam, T, 11, size, "DICT_5X5_250", fx, rng)
        t = k / FPS
        dets = det.detect(img)
        ms: tuple[MarkerObservation, ...] = ()
        if dets:
            seen += 1
            p = estimate_pose(dets[0], cam, size)
            raw.append(p.distance)
            ms = (to_observation(p, cam, np.eye(4), t),)
        o = trk.update(Observation(t, ms, None, cam, np.eye(4)))
        if o.markers and k >= n // 4:  # after the filter settled
            tracked.append(o.markers[0].distance)
    tail = raw[len(raw) // 4 :]
    return {
        "distance_m": distance,
        "detection_rate": seen / n,
        "std_raw_m": float(np.std(tail, ddof=1)) if len(tail) > 2 else math.nan,
        "std_tracked_m": float(np.std(tracked, ddof=1)) if len(tracked) > 2 else math.nan,
        "bias_raw_m": float(np.mean(raw)) - float(np.linalg.norm(T[:3, 3])) if raw else math.nan,
    }


def _fit_c(rows: list[dict[str, Any]], key: str) -> float:
    z = np.array([r["distance_m"] for r in rows if math.isfinite(r[key])])
    s = np.array([r[key] for r in rows if math.isfinite(r[key])])
    if z.size == 0:
        return math.nan
    return float(np.sum(s * z**2) / np.sum(z**4))  # least squares for s = c z²


def run(quick: bool, out: Path) -> SuiteOutput:
    cv2.setNumThreads(1)
    dists = [0.5, 1.5] if quick else [0.3, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0]
    n = 10 if quick else 60
    configs = (
        [(640, 480, 0.1), (320, 240, 0.1)]
        if quick
        else [(640, 480, 0.05), (640, 480, 0.1), (640, 480, 0.15), (320, 240, 0.1),
              (1280, 960, 0.1)]
    )  # fmt: skip
    rows: list[dict[str, Any]] = []
    summary: list[dict[str, Any]] = []
    for ci, (w, h, size) in enumerate(configs):
        cfg = [
            {
                "width": w,
                "height": h,
                "marker_size_m": size,
                **series(w, h, size, d, n, 100 * ci + j),
            }
            for j, d in enumerate(dists)
        ]
        rows += cfg
        summary.append({
            "width": w, "height": h, "marker_size_m": size,
            "c_raw": _fit_c(cfg, "std_raw_m"), "c_tracked": _fit_c(cfg, "std_tracked_m"),
            "max_detected_distance_m": max(
                (r["distance_m"] for r in cfg if r["detection_rate"] > 0.5), default=math.nan
            ),
        })  # fmt: skip
    t = Table("noise: std of the estimated distance (mm), raw -> tracked",
              ["resolution", "size (m)", *[f"{d:g} m" for d in dists], "c raw", "c tracked"])  # fmt: skip
    for s in summary:
        cells = [r for r in rows if (r["width"], r["marker_size_m"]) == (s["width"],
                 s["marker_size_m"])]  # fmt: skip
        t.add(
            f"{s['width']}x{s['height']}", s["marker_size_m"],
            *[_pair(r) for r in cells], s["c_raw"], s["c_tracked"],
        )  # fmt: skip
    red = [r["std_tracked_m"] / r["std_raw_m"] for r in rows
           if r["std_raw_m"] and math.isfinite(r["std_raw_m"]) and math.isfinite(r["std_tracked_m"])]  # fmt: skip
    data = {
        "rows": rows,
        "summary": summary,
        "frames_per_point": n,
        "noise_sigma": NOISE_SIGMA,
        "median_tracked_over_raw_std": float(np.median(red)) if red else math.nan,
    }
    return SuiteOutput(data, [t], [_plot(rows, configs, out)])


def _pair(r: dict[str, Any]) -> str:
    if not math.isfinite(r["std_raw_m"]):
        return "not seen" if r["detection_rate"] < 0.5 else "—"
    return f"{1e3 * r['std_raw_m']:.2f} -> {1e3 * r['std_tracked_m']:.2f}"


def _plot(rows: list[dict[str, Any]], configs: list[tuple[int, int, float]], out: Path) -> str:
    fig, axes = new_figure(2, 1, (11.0, 4.0))
    for w, h, size in configs:
        ax = axes[0, 0] if w == 640 else axes[0, 1]
        ax2 = axes[0, 1] if w == 640 and size == 0.1 else None  # the reference on both
        rs = [r for r in rows if (r["width"], r["marker_size_m"]) == (w, size)]
        z = [r["distance_m"] for r in rs]
        for a, label in ((ax, f"{size:g} m" if w == 640 else f"{w}x{h}"),
                         (ax2, f"{w}x{h}")):  # fmt: skip
            if a is None:
                continue
            (ln,) = a.semilogy(z, [1e3 * r["std_raw_m"] for r in rs], "o-", ms=3,
                               label=f"{label} raw")  # fmt: skip
            a.semilogy(z, [1e3 * r["std_tracked_m"] for r in rs], "s--", ms=3,
                       color=ln.get_color(), label=f"{label} tracked")  # fmt: skip
    axes[0, 0].set_title("distance std vs distance, per marker size (640x480)")
    axes[0, 1].set_title("per resolution (0.1 m marker, 62.2° lens)")
    for ax in axes.flat:
        ax.set_xlabel("distance (m)")
        ax.set_ylabel("std of estimated distance (mm)")
        ax.legend(fontsize=7)
    return save_figure(fig, out, "noise.png")
