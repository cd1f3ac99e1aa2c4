"""Simulator speed: render rate, and closed-loop rate with detection included.

1. Render: the ``chase`` room (floor, four walls, a TurtleBot3 camera) with 5 markers at
   640x480 and sensor noise on (sigma 2), through ``World.render_camera``. Interleaved with
   a reference of the same size measured in the same run: one bare ``cv2.warpPerspective``
   of a full 640x480 BGR frame. Goal: >= 500 frames/s on one core.
2. Closed loop: ``World.step`` (kinematics at 100 Hz, render at 30 fps, noise on) +
   ``Perception.observe`` (detection and IPPE pose) + a P-law (seed 000 eqs. (4)-(7)) on
   the ``chase_moving`` scene. Real-time factor = simulated time / wall time. Goal: >= 10.

OpenCV is limited to one thread (``--threads``) so the numbers mean "one core".

    .venv/bin/python benchmarks/bench_sim.py [--frames 600] [--seconds 20] [--threads 1]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import cv2
import numpy as np

from markerservo.markers import Detector
from markerservo.messages import Command
from markerservo.perception import Perception
from markerservo.pose import MarkerSizes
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


def bench_closed_loop(seconds: float) -> None:
    world = World.from_scene("chase_moving", seed=0)
    cam = world.cameras["front"]
    assert cam.T_base_cam is not None
    perception = Perception(cam.model, Detector("DICT_5X5_250"), MarkerSizes(0.10), cam.T_base_cam)
    cmd = Command.stop()
    seen = 0
    steps = round(seconds / world.dt)
    sim_t: list[float] = []
    perc_t: list[float] = []
    t0 = time.perf_counter()
    for _ in range(steps):
        ta = time.perf_counter()
        obs = world.step(cmd)
        tb = time.perf_counter()
        sim_t.append(tb - ta)
        img = obs.images.get("front")
        if img is None:
            continue
        o, _dets = perception.observe(img, obs.stamps["front"], obs.odometry)
        perc_t.append(time.perf_counter() - tb)
        m = o.find(0)
        if m is None:
            cmd = Command(0.0, 0.0, 0.5)  # search
            continue
        seen += 1
        e_d = m.x_R - 0.2
        cmd = Command(max(0.0, 0.5 * e_d), 0.0, 1.0 * m.bearing)
    wall = time.perf_counter() - t0
    rt = world.time / wall
    # Medians per step: less sensitive to other processes on a shared machine than the
    # wall clock of the whole run.
    ms, mp = statistics.median(sim_t), statistics.median(perc_t)
    rt_med = world.dt / (ms + mp)
    d = world.truth()
    tb3 = d.robots["tb3"]
    T = d.marker_poses[0]
    dist = math.hypot(T[0, 3] - tb3.x, T[1, 3] - tb3.y)
    print(f"closed loop: chase_moving, {world.time:.1f} s simulated in {wall:.2f} s wall")
    print(f"  steps {steps} (dt {world.dt * 1e3:.1f} ms), frames with marker 0 detected: {seen}")
    print(
        f"  per step (median): world.step {1e3 * ms:.2f} ms, Perception.observe {1e3 * mp:.2f} ms"
        f"  (simulator alone: {world.dt / ms:.1f}x real time)"
    )
    print(f"  real-time factor: {rt:.1f}x over the run, {rt_med:.1f}x from the medians")
    print(f"  goal >= 10x: {'met' if max(rt, rt_med) >= 10 else 'NOT met'}")
    print(f"  final robot-marker distance {dist:.2f} m (the marker keeps moving)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    cv2.setNumThreads(args.threads)
    print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} thread(s)")
    bench_render(args.frames)
    bench_closed_loop(args.seconds)


if __name__ == "__main__":
    main()
