"""overhead-nav (seed 002): mapping + planning time on a 1280x960 overhead frame.

The simulator's ``overhead_arena`` (seed 002's fish-eye, intrinsics scaled to 1280x960 and
to 640x480 as in the seed) renders one frame; the behaviour's settings map it and plan.
Each row is a median over ``--reps`` runs, side by side in one process with a reference
measured on the same frame: the seed's per-frame pipeline, ``cv2.fisheye.undistortImage``
(maps rebuilt on every call, as the seed's ``cv2.undistort``) + ``detectMarkers``.

* PLAN: the behaviour's whole first step (map + locate the markers + A* + way points);
* map / locate / plan: its parts (``OverheadMapper.build``, marker detection on the raw
  frame with the corners mapped into the view, ``plan_path``);
* follow: the per-frame robot localisation while driving (a window around the last
  marker position), and the same on the whole frame;
* no path: a wall of boxes across the arena, from the frame to FAILED.

    .venv/bin/python benchmarks/bench_overhead.py [--reps 15]
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import cv2
import numpy as np

from markerservo.behaviors.overhead_nav import OverheadNav
from markerservo.bench.timing import fix_threads, interleaved_ms
from markerservo.errors import PlanFailure
from markerservo.messages import Command, Observation
from markerservo.planning import plan_path
from markerservo.sim.arenas import wall_layout
from markerservo.sim.scene import load_scene, read_scene_dict, resolve_scene, validate
from markerservo.sim.world import World


def scaled(data: dict[str, Any], width: int) -> dict[str, Any]:
    """The scene with the overhead camera's intrinsics scaled to ``width`` (4:3)."""
    cam = data["cameras"]["overhead"]
    k = width / cam["intrinsics"]["width"]
    fx, fy, cx, cy = cam["intrinsics"]["K"]
    cam["intrinsics"].update(
        width=width,
        height=round(cam["intrinsics"]["height"] * k),
        K=[fx * k, fy * k, (cx + 0.5) * k - 0.5, (cy + 0.5) * k - 0.5],
    )
    data["cameras"] = {"overhead": cam}
    return data


def frame_of(world: World) -> np.ndarray:
    return world.step(Command.stop()).images["overhead"]


def nav_for(world: World) -> OverheadNav:
    spec = world.scene.cameras[0]
    return OverheadNav(camera=spec.model, T_world_cam=spec.pose)


def measure(width: int, reps: int) -> None:
    base = read_scene_dict(resolve_scene("overhead_arena"))
    world = World(validate(scaled(base, width), source="overhead_arena"), seed=0)
    image = frame_of(world)
    obs = Observation(t=world.time, image=image)

    nav = nav_for(world)
    t0 = time.perf_counter()
    nav.step(obs)  # the first step also builds the mapper (undistortion maps): set-up
    t_setup = 1e3 * (time.perf_counter() - t0)

    def first_step() -> None:
        nav.reset()  # a new run on the same camera: the mapper is kept
        nav.step(obs)
        assert nav.state == "FOLLOW", nav.reason

    mapper = nav._mapper
    assert mapper is not None and nav.plan is not None
    arena = nav.arena
    assert arena is not None
    nav._locate(obs, mapper, robot_only=True)  # sets the window
    window = nav._last_px

    def follow() -> None:
        nav._last_px = window  # the other stages move it between rounds
        nav._locate(obs, mapper, robot_only=True)

    def full_frame() -> None:
        nav._last_px = None
        nav._locate(obs, mapper, robot_only=True)

    cam = mapper.camera
    ref_det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_250))

    def reference() -> None:
        und = cv2.fisheye.undistortImage(image, cam.K, cam.dist, Knew=cam.K)
        ref_det.detectMarkers(cv2.cvtColor(und, cv2.COLOR_BGR2GRAY))

    wall_data = scaled(wall_layout(0).scene_dict(), width)
    wall_world = World(validate(wall_data, source="wall"), seed=0)
    wall_obs = Observation(t=0.1, image=frame_of(wall_world))

    wall_nav = nav_for(wall_world)

    def no_path() -> None:
        wall_nav.reset()
        wall_nav.step(wall_obs)
        assert wall_nav.plan is not None and wall_nav.plan.failure is PlanFailure.NO_PATH, (
            wall_nav.reason
        )

    # every stage in every round, the order rotating: one machine state for all ratios
    t = interleaved_ms({
        "plan": first_step, "map": lambda: mapper.build(image),
        "locate": lambda: nav._locate(obs, mapper), "astar": lambda: plan_path(arena),
        "follow": follow, "full": full_frame, "ref": reference, "fail": no_path,
    }, reps)  # fmt: skip
    t_plan_step, t_map, t_locate, t_astar = t["plan"], t["map"], t["locate"], t["astar"]
    t_roi, t_full, t_ref, t_fail = t["follow"], t["full"], t["ref"], t["fail"]
    h = image.shape[0]
    print(
        f"{width}x{h:<5}| {t_plan_step:7.1f} {t_map:6.1f} {t_locate:6.1f} {t_astar:6.1f} | "
        f"{t_roi:6.2f} {t_full:6.2f} | {t_ref:6.1f} | {t_plan_step / t_ref:8.2f} "
        f"{t_roi / t_ref:10.3f} | {t_fail:7.1f} | {t_setup:6.0f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=15)
    args = ap.parse_args()
    load_scene("overhead_arena")  # fail early if the scene is missing
    print(fix_threads(1))
    print(f"overhead_arena frame, behaviour defaults (2.5 cm cells); median of {args.reps}, ms")
    header = (
        f"{'frame':9} | {'PLAN':>7} {'map':>6} {'locate':>6} {'A*':>6} | {'follow':>6} "
        f"{'(full)':>6} | {'ref':>6} | {'PLAN/ref':>8} {'follow/ref':>10} | {'no-path':>7} | "
        f"{'set-up':>6}"
    )
    print(header)
    print("-" * len(header))
    for width in (1280, 640):
        measure(width, args.reps)
    print(
        "PLAN = the behaviour's first step (map + locate + A* + way points); ref = "
        "fisheye.undistortImage + detectMarkers of the same frame (the seed's per-frame work); "
        "follow = per-frame robot pose in a window, (full) = on the whole frame; "
        "set-up = once per camera (undistortion maps), not in PLAN"
    )


if __name__ == "__main__":
    main()
