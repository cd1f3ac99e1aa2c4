"""Detection on regions of interest (markerservo.roi_tracking): is it safe, is it faster?

1. Safety, closed loop. Every behaviour in its scene (chase in chase and chase_moving,
   search-and-stop in search, pick-and-follow in robomaster_pick, overhead-nav in
   overhead_arena) over several seeds under realistic sensing, run as ``runner.run`` runs
   it (``build_loop``, the same drive loop and judge), with ROI on. On every camera frame
   the full-frame detector also runs on the side (not fed to the behaviour) and the two
   are compared: frames where the full frame finds a marker the ROI pass missed, how
   many frames late a marker entering the view was found (a full pass comes every
   ``full_every`` frames), misses of a marker already tracked (should be none: a tracked
   marker not found in its region triggers a full pass in the same frame), the largest
   corner difference.
2. The same runs with ROI off: success and the true final errors, ROI on vs off.
3. Time per frame, on the frames of each ROI run replayed: ROI detection and full-frame
   detection interleaved frame by frame (order alternating), ``cv2.setNumThreads(1)``;
   and the floor, OpenCV's two adaptive-threshold + contour passes on the same pixels
   (the whole frame, or the regions).

    .venv/bin/python benchmarks/bench_roi.py [--seeds 0 1 2] [--json out.json]

overhead-nav's own detection runs in its planner (``planning.mapping``), not through the
loop's perception: ROI only changes what is drawn there, and its audit still compares them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import time
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from markerservo.behaviors import make_behavior
from markerservo.loop import LoopStep, ServoLoop
from markerservo.markers import Detector, default_parameters
from markerservo.roi_tracking import RoiConfig, RoiState, detect_roi, plan_regions
from markerservo.runner import RunConfig, _drive, _finish, build_loop
from markerservo.sim.evaluation import RunEvaluation
from markerservo.sim.sensing import profile_for
from markerservo.sim.world import World

RUNS = [
    ("chase", "chase"),
    ("chase", "chase_moving"),
    ("search-and-stop", "search"),
    ("pick-and-follow", "robomaster_pick"),
    ("overhead-nav", "overhead_arena"),
]
MAX_KEPT_FRAMES = 400  # frames kept per run for the timing replay


@dataclass
class Audit:
    """Watches the loop: the full-frame detection beside the ROI one, frame by frame."""

    loop: ServoLoop
    keep: bool = True
    wants_frames: bool = True  # a fixed camera's perception runs only when drawn
    frames: int = 0
    frames_missed: int = 0  # frames where full found a marker ROI did not
    marker_misses: int = 0  # (frame, marker) pairs
    tracked_misses: int = 0  # misses of a marker ROI had found the frame before
    extra: int = 0  # markers ROI found that full did not
    late: list[int] = field(default_factory=list)  # frames late, per marker appearance
    max_corner_diff_px: float = 0.0
    kept: list[np.ndarray] = field(default_factory=list)
    _prev_full: set[tuple[str, int]] = field(default_factory=set)
    _prev_roi: set[tuple[str, int]] = field(default_factory=set)
    _pending: dict[tuple[str, int], int] = field(default_factory=dict)  # appeared, not found

    def on_step(self, step: LoopStep) -> None:
        if step.image is None or step.percept is None:
            return
        p = self.loop.perception
        full = {(d.dictionary, d.id): d for d in p.detector.detect(step.image, "bgr", p.camera)}
        roi = {(d.dictionary, d.id): d for d in step.percept.detections}
        self.frames += 1
        if self.keep and len(self.kept) < MAX_KEPT_FRAMES:
            self.kept.append(step.image.copy())
        missed = set(full) - set(roi)
        self.frames_missed += bool(missed)
        self.marker_misses += len(missed)
        self.tracked_misses += len(missed & self._prev_roi)
        self.extra += len(set(roi) - set(full))
        for k in set(full) & set(roi):
            diff = float(np.abs(full[k].corners - roi[k].corners).max())
            self.max_corner_diff_px = max(self.max_corner_diff_px, diff)
        for k in set(full) - self._prev_full:  # entered the view (as the full frame sees it)
            self._pending[k] = 0
        for k in list(self._pending):
            if k in roi:
                self.late.append(self._pending.pop(k))
            elif k not in full:  # left again before ROI found it: counted as never found
                self.late.append(-1)
                del self._pending[k]
            else:
                self._pending[k] += 1
        self._prev_full, self._prev_roi = set(full), set(roi)

    def close(self) -> None:
        self.late += [-1] * len(self._pending)
        self._pending.clear()


def closed_loop(
    behavior: str, scene: str, seed: int, roi: bool
) -> tuple[dict[str, Any], Audit | None]:
    config = RunConfig(behavior=behavior, scene=scene, seed=seed, out_dir=None, video=False)
    bhv = make_behavior(behavior)
    world = World.from_scene(scene, seed=seed, profile=profile_for(None, scene))
    loop, camera = build_loop(world, bhv)
    if not roi:
        loop.perception.roi = None
    audit = Audit(loop) if roi else None
    if audit is not None:
        loop.observers.append(audit)
    evaluation = RunEvaluation(world, camera, watch_view=bhv.goal().kind == "stop_in_view")
    loop.observers.append(evaluation)
    wall0 = time.monotonic()
    by = _drive(world, loop, camera, config, None)
    result = _finish(config, world, bhv, loop, evaluation, None, by, wall0)
    return result.metrics, audit


def _floor_ms(gray: np.ndarray, regions: list[tuple[int, int, int, int]] | None) -> float:
    """OpenCV's two adaptive-threshold + contour passes (3 and 23 px windows) on the pixels
    a detection reads: the cost detection cannot go below."""
    p = default_parameters()
    wins = range(p.adaptiveThreshWinSizeMin, p.adaptiveThreshWinSizeMax + 1,
                 p.adaptiveThreshWinSizeStep)  # fmt: skip
    crops = [gray] if regions is None else [gray[y0:y1, x0:x1] for x0, y0, x1, y1 in regions]
    t0 = time.perf_counter()
    for c in crops:
        for w in wins:
            th = cv2.adaptiveThreshold(c, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV,
                                       w, p.adaptiveThreshConstant)  # fmt: skip
            cv2.findContours(th, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    return (time.perf_counter() - t0) * 1e3


def timing(frames: list[np.ndarray], dictionaries: list[str], cfg: RoiConfig) -> dict[str, float]:
    """Per-frame ms, ROI and full interleaved on the same frames (order alternating)."""
    det = Detector(dictionaries)
    state = RoiState()
    roi_ms: list[float] = []
    full_ms: list[float] = []
    roi_floor: list[float] = []
    full_floor: list[float] = []
    for k, img in enumerate(frames):
        regions = plan_regions(state, cfg, img.shape[:2], det.region_guard_px)

        def run_roi(img: np.ndarray = img) -> None:
            detect_roi(det, state, cfg, img)

        def run_full(img: np.ndarray = img) -> None:
            det.detect(img)

        for name, fn in [("roi", run_roi), ("full", run_full)][:: 1 if k % 2 else -1]:
            t0 = time.perf_counter()
            fn()
            (roi_ms if name == "roi" else full_ms).append((time.perf_counter() - t0) * 1e3)
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        # the regions the ROI pass read (a full pass when it fell back or had none)
        used = regions if not state.last_full else None
        roi_floor.append(_floor_ms(gray, used))
        full_floor.append(_floor_ms(gray, None))
    return {
        "frames": len(frames), "roi_ms": statistics.fmean(roi_ms),
        "full_ms": statistics.fmean(full_ms), "roi_floor_ms": statistics.fmean(roi_floor),
        "full_floor_ms": statistics.fmean(full_floor),
        "region_share": state.region_passes / max(1, state.region_passes + state.full_passes),
    }  # fmt: skip


def _errors(m: dict[str, Any]) -> tuple[Any, Any]:
    return m.get("true_final_distance_error_m"), m.get("true_final_heading_error_deg")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--runs", nargs="+", default=[f"{b}@{s}" for b, s in RUNS],
                    help="behaviour@scene pairs")  # fmt: skip
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    cv2.setNumThreads(args.threads)
    cfg = RoiConfig()
    print(f"ROI {cfg}; load average at start {os.getloadavg()}")
    rows = []
    totals = {"runs": 0, "frames": 0, "frames_missed": 0, "marker_misses": 0,
              "tracked_misses": 0, "extra": 0, "appearances": 0, "never": 0}  # fmt: skip
    late_hist: dict[int, int] = {}
    times: list[dict[str, float]] = []
    for pair in args.runs:
        behavior, scene = pair.split("@")
        for seed in args.seeds:
            m_on, audit = closed_loop(behavior, scene, seed, roi=True)
            m_off, _ = closed_loop(behavior, scene, seed, roi=False)
            assert audit is not None
            t = timing(audit.kept, list(audit.loop.perception.detector.names), cfg)
            times.append(t)
            late = [x for x in audit.late if x >= 0]
            for x in late:
                late_hist[x] = late_hist.get(x, 0) + 1
            row = {
                "behavior": behavior, "scene": scene, "seed": seed, "frames": audit.frames,
                "frames_missed": audit.frames_missed, "marker_misses": audit.marker_misses,
                "tracked_misses": audit.tracked_misses, "extra": audit.extra,
                "appearances": len(audit.late), "max_late": max(late, default=0),
                "never_found": audit.late.count(-1),
                "max_corner_diff_px": audit.max_corner_diff_px,
                "success_on": m_on["success"], "success_off": m_off["success"],
                "errors_on": _errors(m_on), "errors_off": _errors(m_off),
                "sim_time_on": m_on["sim_time_s"], "sim_time_off": m_off["sim_time_s"],
                **{f"t_{k}": v for k, v in t.items()},
            }  # fmt: skip
            rows.append(row)
            totals["runs"] += 1
            for k in ("frames", "frames_missed", "marker_misses", "tracked_misses", "extra"):
                totals[k] += row[k]
            totals["appearances"] += row["appearances"]
            totals["never"] += row["never_found"]

            def fmt(e: tuple[Any, Any]) -> str:
                return "/".join("-" if x is None else f"{x:.3f}" for x in e)

            print(f"{behavior:>15} {scene:>15} seed {seed}: {audit.frames} frames, missed in "
                  f"{audit.frames_missed} (tracked {audit.tracked_misses}, extra {audit.extra}), "
                  f"appearances {row['appearances']} max late {row['max_late']} never "
                  f"{row['never_found']}, corner diff {audit.max_corner_diff_px:.2g} px | success "
                  f"on {m_on['success']} off {m_off['success']}, true errors (m/deg) on "
                  f"{fmt(row['errors_on'])} off {fmt(row['errors_off'])} | ms roi "
                  f"{t['roi_ms']:.3f} full {t['full_ms']:.3f} floor roi {t['roi_floor_ms']:.3f} "
                  f"full {t['full_floor_ms']:.3f}, regions {t['region_share']:.0%}", flush=True)  # fmt: skip
    n = sum(t["frames"] for t in times)

    def wmean(key: str) -> float:
        return sum(t[key] * t["frames"] for t in times) / max(n, 1)

    summary = {
        **totals, "late_histogram": dict(sorted(late_hist.items())),
        "roi_ms": wmean("roi_ms"), "full_ms": wmean("full_ms"),
        "roi_floor_ms": wmean("roi_floor_ms"), "full_floor_ms": wmean("full_floor_ms"),
        "timed_frames": n, "same_success": sum(r["success_on"] == r["success_off"] for r in rows),
        "success_on": sum(bool(r["success_on"]) for r in rows),
        "success_off": sum(bool(r["success_off"]) for r in rows),
        "load_average_end": os.getloadavg(), "config": cfg.__dict__,
    }  # fmt: skip
    print(json.dumps({k: v for k, v in summary.items()}, default=str))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"rows": rows, "summary": summary}, f, indent=1, default=str)
    if not math.isfinite(summary["roi_ms"]):
        raise SystemExit(1)


if __name__ == "__main__":
    main()
