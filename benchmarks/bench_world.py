"""Simulator cost per frame, before -> after (issue 16): render, world, several robots, and
the real runner's closed loop, each against the OpenCV calls it makes.

Before is the simulator package (``src/markerservo/sim``) of a git revision (``--baseline``,
default HEAD), loaded beside the working tree's as ``_sim_before``; everything else
(camera, detector, runner) is the working tree's. Every comparison is interleaved: the
two worlds step in lockstep, and which one goes first alternates frame by frame (runs
alternate for the closed loop). OpenCV is held to one thread. Every frame is counted once:
per-frame figures are totals over all measured frames divided by their number.

The OpenCV floor of a stage is the summed time of the OpenCV calls made inside it
(``markerservo.bench.profiler.instrument``: every ``cv2``/``cv2.aruco``/``cv2.fisheye``
function and ``ArucoDetector`` call; a stage's time is exclusive, so the world's excludes
the render it calls). The wrappers cost about a microsecond a call; it is printed.

1. Render: ``chase_moving`` (640x480, noise sigma 2, ideal sensing), the robot following
   the marker on ground truth so that it stays in view; render_camera ms/frame and its
   floor, after in colour and in gray (what the runner uses without video).
2. World: ``World.step`` ms/frame without its render.
3. Several robots: N = 1, 2, 4, 8 TurtleBot3s driving a circle in the chase_moving room,
   each with a 640x480 camera at 30 fps and a marker on its back; world.step ms (render
   included), and the ratio to N = 1.
4. Closed loop: ``runner.run`` (chase, chase_moving, detection, no video, no output
   directory) under the ideal and the realistic profile: the real-time factor of plain
   runs (as ``metrics.json`` has it), and of instrumented runs beside them the ms per
   frame (wall, and CPU of the loop's thread: steadier on a busy machine; the run's set-up
   included), the OpenCV calls' ms per frame and the ratio of the two.

    .venv/bin/python benchmarks/bench_world.py [--baseline REV] [--frames 300] [--seconds 20]
"""

from __future__ import annotations

import argparse
import importlib
import io
import math
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import replace
from functools import partial
from pathlib import Path
from types import ModuleType
from typing import Any

import cv2
import numpy as np

from markerservo.bench.profiler import Profile, instrument
from markerservo.messages import Command
from markerservo.pose import forward_camera

ROOT = Path(__file__).resolve().parents[1]


def load_baseline(rev: str) -> ModuleType:
    """The sim package of ``rev`` as the package ``_sim_before``."""
    data = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "src/markerservo/sim"],
        check=True, capture_output=True,
    ).stdout  # fmt: skip
    tmp = Path(tempfile.mkdtemp(prefix="sim_before_"))
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(tmp, filter="data")
    src = tmp / "src" / "markerservo" / "sim"
    dst = tmp / "_sim_before"
    src.rename(dst)
    for py in dst.rglob("*.py"):
        py.write_text(py.read_text().replace("markerservo.sim", "_sim_before"))
    sys.path.insert(0, str(tmp))
    return importlib.import_module("_sim_before")


def follow_marker(world: Any, marker_id: int = 0) -> Command:
    """Turn towards the marker and keep 0.5 m from it, on ground truth (keeps it in view)."""
    tr = world.truth()
    r = tr.robots[world.controlled]
    T = tr.marker_poses[marker_id]
    dx, dy = T[0, 3] - r.x, T[1, 3] - r.y
    bearing = math.atan2(dy, dx) - r.theta
    bearing = math.atan2(math.sin(bearing), math.cos(bearing))
    return Command(max(0.0, min(0.15, 0.5 * (math.hypot(dx, dy) - 0.5))), 0.0, 2.0 * bearing)


def ring_scene(sim: ModuleType, n: int, turn: int = 0) -> Any:
    """``n`` TurtleBot3s on a 1.2 m circle in the chase_moving room, all driving it
    counter-clockwise, each with a forward 640x480 camera and a marker on its back; the
    ring turned by ``turn`` eighths (the starts are among 8 places 45 degrees apart)."""
    base = sim.load_scene("chase_moving")
    cam0 = base.cameras[0]
    circle = [(1.2 * math.cos(a), 1.2 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 25)]
    # the moving marker keeps facing r0 (its scene's robot is gone)
    markers = [replace(m, motion=replace(m.motion, face="r0")) if m.motion else m
               for m in base.markers]  # fmt: skip
    robots, cameras = [], []
    for k in range(n):
        j = (k * 8 // n + turn) % 8  # which of the 8 places
        a = 2 * math.pi * j / 8
        path = np.array(circle[j * 3 :] + circle[1 : j * 3 + 1])
        robots.append(sim.RobotSpec(f"r{k}", "turtlebot3_burger", 1.2 * math.cos(a),
                                    1.2 * math.sin(a), a + math.pi / 2, path=path,
                                    path_speed=0.15))  # fmt: skip
        cameras.append(sim.CameraSpec(f"cam{k}", cam0.model, forward_camera(0.04, 0.0, 0.1),
                                      f"r{k}", 30.0, 0.0, cam0.effects))  # fmt: skip
        markers.append(sim.MarkerSpec(k + 1, 0.08, sim.upright_pose(-0.1, 0.0, 0.1, math.pi),
                                      mount=f"r{k}"))  # fmt: skip
    base.robots, base.cameras, base.markers = robots, cameras, markers
    base.controlled, base.primary_camera = "r0", "cam0"
    return base


def interleaved(fns: dict[str, Callable[[], object]], frames: int) -> None:
    """Call every function once per frame, the order rotating from frame to frame."""
    names = list(fns)
    for k in range(frames):
        for j in range(len(names)):
            fns[names[(j + k) % len(names)]]()


def stage_ms(p: Profile, stage: str, frames: int) -> tuple[float, float]:
    return 1e3 * p.seconds.get(stage, 0.0) / frames, 1e3 * p.opencv_s.get(stage, 0.0) / frames


def cpu_timed(cls: Any, name: str, cpu: dict[str, float]) -> Any:
    """A subclass of a World class whose render_camera and step add their CPU time (this
    thread) to ``cpu`` (render, and step without its render), so that a busy machine's
    preemption can be told from the cost; its own class, so that stages are told apart."""

    def render_camera(self: Any, *a: Any, **k: Any) -> Any:
        c0 = time.thread_time()
        try:
            return cls.render_camera(self, *a, **k)
        finally:
            cpu[f"render {name}"] += time.thread_time() - c0

    def step(self: Any, *a: Any, **k: Any) -> Any:
        c0, r0 = time.thread_time(), cpu[f"render {name}"]
        try:
            return cls.step(self, *a, **k)
        finally:
            spent = time.thread_time() - c0
            cpu[f"world {name}"] += spent - (cpu[f"render {name}"] - r0)

    return type(f"World_{name.replace(' ', '_')}", (cls,), {"render_camera": render_camera,
                                                             "step": step})  # fmt: skip


def bench_render(before: ModuleType, after: ModuleType, frames: int) -> None:
    worlds = {
        "before": before.World.from_scene("chase_moving", seed=0),
        "after colour": after.World.from_scene("chase_moving", seed=0),
        "after gray": after.World.from_scene("chase_moving", seed=0, color=False),
    }
    for w in worlds.values():
        for _ in range(10):  # warm-up: lens views, textures, the noise banks
            w.step(follow_marker(w))

    def stepper(w: Any) -> Callable[[], object]:
        return lambda: w.step(follow_marker(w))

    stages: list[tuple[object, str, str]] = []
    cpu: dict[str, float] = defaultdict(float)
    for name, w in worlds.items():
        w.__class__ = cls = cpu_timed(type(w), name, cpu)
        stages += [(cls, "render_camera", f"render {name}"), (cls, "step", f"world {name}")]
    with instrument(stages) as prof:
        interleaved({n: stepper(w) for n, w in worlds.items()}, frames)
    seen = {n: len(w.visible_markers(w.primary_camera)) for n, w in worlds.items()}
    calls = {n: prof.calls.get(f"render {n}", 0) for n in worlds}
    print(
        f"1-2. chase_moving 640x480, noise sigma 2, ideal, the robot following the marker; "
        f"{frames} frames each, renders {calls}; wrappers ~"
        f"{1e3 * prof.wrapper_s / frames / len(worlds):.3f} ms/frame; ms/frame wall [CPU]"
    )
    print(
        f"   {'':14s} {'render ms':>16s} {'OpenCV ms':>10s} {'ratio':>6s}   "
        f"{'world ms (no render)':>20s} {'OpenCV ms':>10s}"
    )
    for n in worlds:
        r, rf = stage_ms(prof, f"render {n}", frames)
        wm, wf = stage_ms(prof, f"world {n}", frames)
        rc, wc = (1e3 * cpu[f"{s} {n}"] / frames for s in ("render", "world"))
        print(
            f"   {n:14s} {r:7.3f} [{rc:6.3f}] {rf:10.3f} {r / max(rf, 1e-9):6.2f}   "
            f"{wm:9.3f} [{wc:6.3f}] {wf:10.3f}   (markers in view at the end: {seen[n]})"
        )


def bench_robots(before: ModuleType, after: ModuleType, frames: int) -> None:
    print(
        f"3. N robots with cameras (640x480, 30 fps each, driving a circle), world.step "
        f"ms/frame (render included), {frames} frames. Every N is timed from the same 8 "
        f"starting places (N=1: 8 worlds, one robot each; N=2: 4 ...), and all worlds are "
        f"interleaved, so that the ratios meet the same views and the same machine. "
        f"Wall [CPU of this thread] (x the N=1 cost)"
    )
    kinds = {
        "before": lambda n, r: before.World(ring_scene(before, n, r), seed=0),
        "after colour": lambda n, r: after.World(ring_scene(after, n, r), seed=0),
        "after gray": lambda n, r: after.World(ring_scene(after, n, r), seed=0, color=False),
    }
    sizes = (1, 2, 4, 8)
    worlds = {(k, n, r): make(n, r) for n in sizes for r in range(8 // n)
              for k, make in kinds.items()}  # fmt: skip
    for w in worlds.values():
        for _ in range(5):
            w.step()
    wall = dict.fromkeys(worlds, 0.0)
    cpu = dict.fromkeys(worlds, 0.0)

    def timed(key: tuple[str, int, int], w: Any) -> Callable[[], object]:
        def go() -> None:
            t0, c0 = time.perf_counter(), time.thread_time()
            w.step()
            cpu[key] += time.thread_time() - c0
            wall[key] += time.perf_counter() - t0

        return go

    interleaved({f"{k}": timed(k, w) for k, w in worlds.items()}, frames)

    def per_step(t: dict[tuple[str, int, int], float], k: str, n: int) -> float:
        return 1e3 * sum(t[k, n, r] for r in range(8 // n)) / (8 // n) / frames

    for n in sizes:
        row = []
        for k in kinds:
            ms, cms = per_step(wall, k, n), per_step(cpu, k, n)
            b0, c0 = per_step(wall, k, 1), per_step(cpu, k, 1)
            row.append(f"{k} {ms:6.2f} [{cms:6.2f}] ({ms / b0:4.1f}x [{cms / c0:4.1f}x])")
        drawn = sum(drawn_per_camera(worlds["after gray", n, r]) for r in range(8 // n))
        print(f"   N={n}: " + "  ".join(row) + f"  items a camera drew {drawn / (8 // n):.1f}")


def drawn_per_camera(world: Any) -> float:
    """Mean number of items (robots, markers, the room) a camera of ``world`` draws now."""
    from markerservo.sim.render import render_counted

    counts = []
    for name, cam in world.cameras.items():
        geo = world.geometry(world.time, cam.robot)
        _, drawn = render_counted(cam.model, world.camera_pose(name), geo, gray=True)
        counts.append(len(drawn.names))
    return sum(counts) / len(counts)


def bench_loop(before: ModuleType, after: ModuleType, seconds: float, pairs: int) -> None:
    from markerservo.runner import RunConfig, run

    class Before(before.World):  # type: ignore[name-defined]
        def set_color(self, camera: str, color: bool) -> None:
            pass  # before: always colour

    for profile in ("ideal", "realistic"):
        cfg = RunConfig(behavior="chase", scene="chase_moving", duration=seconds, out_dir=None,
                        video=False, settle_s=None, profile=profile)  # fmt: skip
        sens = after.sensing.profile_named(profile)
        makers: dict[str, Callable[[], Any]] = {
            "before": partial(Before.from_scene, "chase_moving", seed=0, profile=sens),
            "after": partial(after.World.from_scene, "chase_moving", seed=0, profile=sens),
        }
        for make in makers.values():  # warm-up: calibrations, views, banks
            run(RunConfig(behavior="chase", scene="chase_moving", duration=1.0, out_dir=None,
                          video=False, profile=profile), world=make())  # fmt: skip
        rows: dict[str, list[tuple[float, float, float, float]]] = {k: [] for k in makers}
        for k in range(pairs):
            for name in list(makers) if k % 2 == 0 else list(reversed(makers)):
                world = makers[name]()
                plain = run(cfg, world=makers[name]())  # uninstrumented: the runner's factor
                c0 = time.thread_time()
                with instrument([]) as prof:
                    t0 = time.perf_counter()
                    run(cfg, world=world)
                    wall = time.perf_counter() - t0
                cpu = time.thread_time() - c0
                frames = round(world.time * world.cameras[world.primary_camera].fps)
                ocv = sum(prof.opencv_s.values())
                factor = float(plain.metrics["real_time_factor"])
                rows[name].append((factor, wall / frames, ocv / frames, cpu / frames))
        print(
            f"4. closed loop, runner.run chase on chase_moving, {profile} sensing, {seconds:g} s "
            f"simulated, {pairs} runs each (alternating)"
        )
        for name, rs in rows.items():
            rtf = [r[0] for r in rs]
            ms = 1e3 * sum(r[1] for r in rs) / len(rs)
            fl = 1e3 * sum(r[2] for r in rs) / len(rs)
            cpu = 1e3 * sum(r[3] for r in rs) / len(rs)
            print(
                f"   {name:7s} real-time factor {min(rtf):5.1f}-{max(rtf):5.1f}x (plain runs); "
                f"instrumented: {ms:6.3f} ms/frame wall, {cpu:6.3f} CPU "
                f"(x{1e3 / 30 / cpu:4.1f} real time on CPU), OpenCV {fl:6.3f} ms/frame, "
                f"ratio {ms / fl:4.2f}"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", default="HEAD", help="git revision of the 'before' simulator")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--robot-frames", type=int, default=100)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--skip", default="", help="comma list of parts to skip: render,robots,loop")
    args = ap.parse_args()
    cv2.setNumThreads(args.threads)
    import markerservo.sim as after

    before = load_baseline(args.baseline)
    print(
        f"before: sim of {args.baseline}; after: working tree; OpenCV {cv2.__version__}, "
        f"{args.threads} thread(s); load average before: {os.getloadavg()}"
    )
    skip = set(args.skip.split(","))
    if "render" not in skip:
        bench_render(before, after, args.frames)
    if "robots" not in skip:
        bench_robots(before, after, args.robot_frames)
    if "loop" not in skip:
        bench_loop(before, after, args.seconds, args.pairs)
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
