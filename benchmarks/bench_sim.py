"""Simulator speed: render rate, and closed-loop rate with detection included.

1. Render: the ``chase`` room (floor, four walls, a TurtleBot3 camera) with 5 markers at
   640x480 and sensor noise on (sigma 2), through ``World.render_camera``. Interleaved with
   a reference of the same size measured in the same run: one bare ``cv2.warpPerspective``
   of a full 640x480 BGR frame. Goal: >= 500 frames/s on one core.
2. Closed loop: the real runner (``runner.run``: world, render, detection, pose, the chase
   behaviour, limits, observers) on ``chase_moving``, no video and no report, in the ideal
   and the realistic sensing profile. Real-time factor = simulated time / wall time of the
   loop, the median of plain runs; the per-stage split comes from instrumented runs in
   between (``markerservo bench speed`` prints the same). Goal: >= 30x (ideal).

OpenCV is limited to one thread (``--threads``) so the numbers mean "one core".

    .venv/bin/python benchmarks/bench_sim.py [--frames 600] [--seconds 20] [--reps 3] [--threads 1]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import cv2
import numpy as np

from markerservo.bench.speed import measure_loop
from markerservo.markers import Detector
from markerservo.sim import MarkerSpec, World, load_scene, upright_pose


def five_marker_world() -> World:
    scene = load_scene("chase", overrides={"cameras": {"front": {"effects": {"noise_sigma": 2}}}})
    scene.robots[0].x, scene.robots[0].y = -1.2, 0.0
    scene.markers = [
        MarkerSpec(i, 0.10, upright_pose(0.2 + 0.15 * i, -0.5 + 0.25 * i, 0.1, math.pi))
        for i in range(5)
    ]
    return World(scene, seed=0)


def bench_render(frames: int) -> None:
    world = five_marker_world()
    ids = [v.id for v in world.visible_markers("front")]
    found = [d.id for d in Detector().detect(world.render_camera("front"))]
    src = np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    M = np.array([[1.01, 0.02, 3.0], [0.01, 0.99, 2.0], [1e-5, 0.0, 1.0]])
    render_t, ref_t = [], []
    for _ in range(3):  # warm-up (maps, textures, noise bank)
        world.render_camera("front")
    for k in range(frames):
        pair = [("render", lambda: world.render_camera("front")),
                ("ref", lambda: cv2.warpPerspective(src, M, (640, 480)))]  # fmt: skip
        if k % 2:
            pair.reverse()
        for name, fn in pair:
            t0 = time.perf_counter()
            fn()
            (render_t if name == "render" else ref_t).append(time.perf_counter() - t0)
    r, q = statistics.median(render_t), statistics.median(ref_t)
    print(f"render  640x480, {len(ids)} markers visible (detected {found}), noise sigma 2")
    print(f"  render_camera        : {1e3 * r:6.3f} ms/frame  -> {1 / r:7.1f} frames/s (median)")
    print(f"  reference full warp  : {1e3 * q:6.3f} ms/frame  -> {1 / q:7.1f} frames/s")
    print(f"  ratio render / one full-frame warpPerspective: {r / q:.2f}")
    print(f"  goal >= 500 frames/s: {'met' if 1 / r >= 500 else 'NOT met'} on this machine now")


def bench_closed_loop(seconds: float, reps: int) -> None:
    """The real runner (``markerservo.bench.speed``): plain runs for the real-time factor,
    alternating with instrumented ones for the per-stage split; each frame counted once."""
    for profile in ("ideal", "realistic"):
        table, loop = measure_loop(profile, reps, seconds)
        rtf = loop["real_time_factor"]
        print(table.title)
        print("  " + " | ".join(f"{c:>15}" for c in table.columns))
        for row in table.rows:
            print("  " + " | ".join(f"{c:>15}" for c in row))
        print(f"  real-time factor of {len(rtf)} plain runs: median {statistics.median(rtf):.1f}x "
              f"(min {min(rtf):.1f}, max {max(rtf):.1f}); goal >= 30x (ideal)")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    cv2.setNumThreads(args.threads)
    print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} thread(s)")
    bench_render(args.frames)
    bench_closed_loop(args.seconds, args.reps)


if __name__ == "__main__":
    main()
