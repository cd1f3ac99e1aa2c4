"""Overhead of ``markerservo.markers.Detector`` over calling OpenCV's ArucoDetector directly.

Same frames (rendered 5X5_250 markers at 0.5-2 m, clean and noisy, plus the 11 real
AprilTag photos if ../shared/data is there), same parameters, same BGR input, the two
calls interleaved (alternating which goes first) in one run, OpenCV on one thread. Prints
the median time per frame of each and the ratio of their sums. The overall ratio counts
each frame once, with its own dictionary; the two-dictionary pass over all frames is
reported apart (it is a different call, not more frames). Goal: wrapper / raw <= 1.05.

    .venv/bin/python benchmarks/bench_detect.py [--reps 30]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the test renderer
from synthetic import Placed, pose_facing, render  # noqa: E402

from markerservo.markers import Detector, default_parameters, get_dictionary  # noqa: E402

REAL = ROOT.parent / "shared" / "data" / "real" / "apriltag"


def rendered_frames() -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    frames = []
    for z in (0.5, 1.0, 2.0):
        for k in range(4):
            markers = [
                Placed(
                    "DICT_5X5_250",
                    int(rng.integers(0, 250)),
                    0.10,
                    pose_facing(
                        rng.uniform(-0.2, 0.2) * z,
                        rng.uniform(-0.15, 0.15) * z,
                        z,
                        roll=rng.uniform(-3, 3),
                        pitch=rng.uniform(-0.5, 0.5),
                        yaw=rng.uniform(-0.5, 0.5),
                    ),
                )
            ]
            img = render(markers, noise_sigma=3.0 * (k % 2), seed=k)
            frames.append(cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    return frames


def real_frames() -> list[np.ndarray]:
    if not REAL.is_dir():
        return []
    return [cv2.imread(str(p)) for p in sorted(REAL.glob("*.png"))]


def _raw_call(dictionaries: list[str]) -> Callable[[np.ndarray], int]:
    """OpenCV's own detector, the way one would call it without markerservo."""
    raw = cv2.aruco.ArucoDetector(get_dictionary(dictionaries[0]), default_parameters())
    if len(dictionaries) == 1:

        def one(f: np.ndarray) -> int:
            _c, ids, _r = raw.detectMarkers(f)
            return 0 if ids is None else len(ids)

        return one
    raw.setDictionaries([get_dictionary(d) for d in dictionaries])

    def multi(f: np.ndarray) -> int:
        _c, ids, _r, _k = raw.detectMarkersMultiDict(f)
        return 0 if ids is None else len(ids)

    return multi


def bench(
    frames: list[np.ndarray], dictionaries: list[str], reps: int, refine_edges: bool = False
) -> tuple[float, float, int, int]:
    """(sum of median wrapper times, sum of median raw times, wrapper ids, raw ids)."""
    wrapper = Detector(dictionaries, refine_edges=refine_edges)
    raw = _raw_call(dictionaries)
    t_wrap: list[list[float]] = [[] for _ in frames]
    t_raw: list[list[float]] = [[] for _ in frames]
    n_wrap = n_raw = 0
    for rep in range(reps):
        for i, f in enumerate(frames):
            order = (0, 1) if (rep + i) % 2 == 0 else (1, 0)
            for which in order:
                t0 = time.perf_counter()
                if which == 0:
                    dets = wrapper.detect(f)
                    dt = time.perf_counter() - t0
                    t_wrap[i].append(dt)
                    n_wrap += len(dets) if rep == 0 else 0
                else:
                    n = raw(f)
                    dt = time.perf_counter() - t0
                    t_raw[i].append(dt)
                    n_raw += n if rep == 0 else 0
    med_w = sum(statistics.median(t) for t in t_wrap)
    med_r = sum(statistics.median(t) for t in t_raw)
    return med_w, med_r, n_wrap, n_raw


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=30)
    args = ap.parse_args()
    cv2.setNumThreads(1)  # the machine is shared; one thread keeps the two calls comparable
    rendered = rendered_frames()
    suites = [("rendered 5X5_250", rendered, ["DICT_5X5_250"])]
    real = real_frames()
    if real:
        suites.append(("real apriltag_36h11", real, ["DICT_APRILTAG_36h11"]))
    else:
        print(f"(real photos not found at {REAL}; rendered frames only)")
    both = ["DICT_5X5_250", "DICT_APRILTAG_36h11"]
    suites.append(("all, 2 dicts in 1 pass", rendered + real, both))
    print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} thread(s), {args.reps} "
          f"repetitions, interleaved; load average {os.getloadavg()[0]:.2f}")  # fmt: skip
    tot_w = tot_r = 0.0
    for k, (name, frames, dictionaries) in enumerate(suites):
        w, r, nw, nr = bench(frames, dictionaries, args.reps)
        if k < len(suites) - 1:  # the last suite repeats the frames of the others
            tot_w, tot_r = tot_w + w, tot_r + r
        print(
            f"{name:22s} {len(frames):3d} frames  Detector {1e3 * w / len(frames):7.3f} ms/frame"
            f"  raw {1e3 * r / len(frames):7.3f} ms/frame  ratio {w / r:.3f}"
            f"  (markers found: {nw} vs {nr})"
        )
    print(f"overall ratio Detector/raw = {tot_w / tot_r:.3f}, each frame once (goal <= 1.05)")
    # The optional edge refinement is extra work, not wrapper overhead: its cost, apart.
    frames = suites[-1][1]
    for refine in (False, True):
        w, r, _, _ = bench(frames, suites[-1][2], max(5, args.reps // 3), refine_edges=refine)
        label = "refine_edges=True " if refine else "refine_edges=False"
        print(f"{label}: Detector/raw = {w / r:.3f} on {len(frames)} frames")


if __name__ == "__main__":
    main()
