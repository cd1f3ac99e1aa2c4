"""``bench lighting`` (seed 000 question 4): detection rate and corner jitter vs brightness,
contrast, sensor noise and motion blur; false negatives counted; before/after tracking.

A static marker (5X5_250, 0.1 m, turned 20°) at 1 m and 2 m is rendered in runs of frames
(30 fps, a fresh noise draw each, σ = 2 on top of each setting except the noise sweep).
Lighting is the simulator's (``Effects``: out = 255 ((c (in − 127.5) + 127.5 + b) / 255)^γ);
motion blur is the average of renders over a 1/30 s exposure with the marker sliding
sideways, given as the blur length in pixels (drawn per frame in 0.5-1.5x the level, as a
robot's turn rate varies, so detection near the limit comes and goes). Per setting: the detection rate (misses are
false negatives; any other id would be a false positive), the corner jitter (RMS over the
four corners of each corner's std, px) and the corner bias to the true corners (px); the
tracked columns are what ``MarkerTracker`` hands a behaviour (coasting bridges misses,
corners reprojected from the smoothed pose).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from markerservo.bench.common import (
    facing_pose,
    render,
    render_blurred,
    robot_camera,
    true_corners,
)
from markerservo.bench.results import SuiteOutput, Table, new_figure, save_figure
from markerservo.markers import Detector
from markerservo.messages import MarkerObservation, Observation
from markerservo.perception import to_observation
from markerservo.pose import estimate_pose
from markerservo.sim.render import Effects, apply_effects
from markerservo.tracking import MarkerTracker

FPS = 30.0
SIZE = 0.1
MID = 23
BASE_NOISE = 2.0

SWEEPS_FULL: dict[str, list[float]] = {
    "brightness": [-200.0, -150.0, -100.0, -50.0, 0.0, 50.0, 100.0, 150.0, 200.0],
    "contrast": [0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0, 1.5],
    "noise_sigma": [0.0, 5.0, 10.0, 20.0, 30.0, 45.0, 60.0],
    "blur_px": [0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 16.0, 24.0],
}
SWEEPS_QUICK: dict[str, list[float]] = {
    "brightness": [-150.0, 0.0],
    "contrast": [0.1, 1.0],
    "noise_sigma": [30.0],
    "blur_px": [12.0],
}


def _effects(kind: str, level: float) -> Effects:
    if kind == "brightness":
        return Effects(noise_sigma=BASE_NOISE, brightness=level)
    if kind == "contrast":
        return Effects(noise_sigma=BASE_NOISE, contrast=level)
    if kind == "noise_sigma":
        return Effects(noise_sigma=level)
    return Effects(noise_sigma=BASE_NOISE)


def _jitter(corners: list[np.ndarray]) -> float:
    if len(corners) < 3:
        return math.nan
    c = np.asarray(corners)  # (n, 4, 2)
    return float(np.sqrt(np.mean(np.sum(c.std(axis=0, ddof=1) ** 2, axis=1))))


def measure(kind: str, level: float, distance: float, n: int, seed: int) -> dict[str, Any]:
    cam = robot_camera()
    det = Detector("DICT_5X5_250")
    rng = np.random.default_rng(seed)
    T = facing_pose(0.05, 0.02, distance, yaw=math.radians(20))
    truth = true_corners(cam, T, SIZE)
    fx = _effects(kind, level)
    trk = MarkerTracker()
    raw_c: list[np.ndarray] = []
    trk_c: list[np.ndarray] = []
    hits = tracked = wrong = 0
    for k in range(n):
        t = k / FPS
        if kind == "blur_px":
            # blur length = speed · exposure, drawn per frame in [0.5, 1.5] x the level (a
            # robot's turn rate varies); the average of renders over the 1/30 s exposure
            blur = level * float(rng.uniform(0.5, 1.5))
            img = apply_effects(render_blurred(cam, T, blur * FPS, 1.0 / FPS, MID, SIZE), fx, rng)
        else:
            img = render(cam, T, MID, SIZE, "DICT_5X5_250", fx, rng)
        dets = det.detect(img)
        wrong += sum(1 for d in dets if d.id != MID)
        mine = [d for d in dets if d.id == MID]
        ms: tuple[MarkerObservation, ...] = ()
        if mine:
            hits += 1
            raw_c.append(mine[0].corners)
            ms = (to_observation(estimate_pose(mine[0], cam, SIZE), cam, np.eye(4), t),)
        o = trk.update(Observation(t, ms, None, cam, np.eye(4)))
        found = [m for m in o.markers if m.id == MID]
        if found and k > 0:
            tracked += 1
            trk_c.append(found[0].corners)
    bias = float(np.mean(np.linalg.norm(np.asarray(raw_c) - truth, axis=2))) if raw_c else math.nan
    return {
        "kind": kind,
        "level": level,
        "distance_m": distance,
        "frames": n,
        "detection_rate": hits / n,
        "false_negatives": n - hits,
        "false_positives": wrong,
        "tracked_rate": tracked / (n - 1),
        "corner_jitter_px": _jitter(raw_c),
        "tracked_corner_jitter_px": _jitter(trk_c),
        "corner_bias_px": bias,
    }


def run(quick: bool, out: Path) -> SuiteOutput:
    cv2.setNumThreads(1)
    sweeps = SWEEPS_QUICK if quick else SWEEPS_FULL
    dists = [1.0] if quick else [1.0, 2.0]
    n = 8 if quick else 45
    rows = []
    seed = 0
    for kind, levels in sweeps.items():
        for lv in levels:
            for d in dists:
                rows.append(measure(kind, lv, d, n, seed))
                seed += 1
    t = Table("lighting: detection rate (raw -> tracked), corner jitter px (raw -> tracked)",
              ["setting", "level", "d (m)", "detected", "false neg", "false pos", "jitter px",
               "bias px"])  # fmt: skip
    for r in rows:
        t.add(
            r["kind"], r["level"], r["distance_m"],
            f"{r['detection_rate']:.2f} -> {r['tracked_rate']:.2f}", r["false_negatives"],
            r["false_positives"],
            f"{_f(r['corner_jitter_px'])} -> {_f(r['tracked_corner_jitter_px'])}",
            r["corner_bias_px"],
        )  # fmt: skip
    data = {
        "rows": rows,
        "frames_per_setting": n,
        "base_noise_sigma": BASE_NOISE,
        "total_false_negatives": sum(r["false_negatives"] for r in rows),
        "total_false_positives": sum(r["false_positives"] for r in rows),
    }
    return SuiteOutput(data, [t], [_plot(rows, sweeps, dists, out)])


def _f(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{x:.3f}"


def _plot(rows: list[dict[str, Any]], sweeps: dict[str, list[float]], dists: list[float],
          out: Path) -> str:  # fmt: skip
    fig, axes = new_figure(4, 2, (16.0, 6.6))
    xl = {"brightness": "brightness offset (grey levels)", "contrast": "contrast factor",
          "noise_sigma": "noise σ (grey levels)", "blur_px": "motion blur length (px)"}  # fmt: skip
    for j, kind in enumerate(sweeps):
        for d in dists:
            rs = [r for r in rows if r["kind"] == kind and r["distance_m"] == d]
            x = [r["level"] for r in rs]
            (ln,) = axes[0, j].plot(x, [r["detection_rate"] for r in rs], "o-", ms=3,
                                    label=f"{d:g} m raw")  # fmt: skip
            axes[0, j].plot(x, [r["tracked_rate"] for r in rs], "s--", ms=3,
                            color=ln.get_color(), label=f"{d:g} m tracked")  # fmt: skip
            axes[1, j].semilogy(x, [r["corner_jitter_px"] for r in rs], "o-", ms=3,
                                color=ln.get_color(), label=f"{d:g} m raw")  # fmt: skip
            axes[1, j].semilogy(x, [r["tracked_corner_jitter_px"] for r in rs], "s--", ms=3,
                                color=ln.get_color(), label=f"{d:g} m tracked")  # fmt: skip
        axes[0, j].set_ylim(-0.05, 1.05)
        axes[0, j].set_ylabel("fraction of frames with the marker")
        axes[1, j].set_ylabel("corner jitter (px, RMS std)")
        axes[1, j].set_xlabel(xl[kind])
        axes[1, j].set_ylim(bottom=1e-3)  # a noise-free image has zero jitter
        axes[0, j].set_title(kind.replace("_", " "))
        axes[0, j].legend(fontsize=7)
        axes[1, j].legend(fontsize=7)
    return save_figure(fig, out, "lighting.png")
