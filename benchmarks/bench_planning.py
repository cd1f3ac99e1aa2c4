"""Seed 002 mapping + planning time on a 1280x960 overhead image, split by stage.

A 3 x 3 m arena with red boxes, the robot (marker 0 on a 0.192 m body) and the target
(marker 1 on the floor), rendered by ``planning.synthetic`` for a pinhole and a fish-eye
camera 2.5 m above the floor. For each camera and grid (seed 40 px cells, 5 cm and 2 cm
floor cells) it prints the median time of each stage, and how A* compares with two
references measured in the same run on the same blocked grid:

* mapping (undistort + detect + obstacle mask + grid) -- "A* must not be the slow part";
* ``scipy.sparse.csgraph.dijkstra`` (C) on the same no-corner-cutting 8-connected graph,
  graph construction included, as a compiled baseline for the hand-written A*.

It also times a layout with no path (a wall across the arena) from image to FAILED.

    .venv/bin/python benchmarks/bench_planning.py [--reps 15]
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from markerservo.bench.timing import fix_threads, interleaved_ms
from markerservo.camera import CameraModel
from markerservo.errors import PlanFailure
from markerservo.planning import (
    GroundPlane,
    OverheadMapper,
    astar,
    grid_from_ground,
    grid_from_image_mask,
    obstacle_mask,
    shorten_path,
)
from markerservo.planning.synthetic import (
    Box,
    Disc,
    FlatMarker,
    OverheadScene,
    downward_camera_pose,
    render_overhead,
)

W, H = 1280, 960
CAMERAS = {
    "pinhole": CameraModel.from_fov(W, H, 80),
    "fisheye": CameraModel(
        np.array([[600.0, 0, 639.5], [0, 600.0, 479.5], [0, 0, 1]]),
        [-0.02, 0.004, 0.0, 0.0],
        W,
        H,
        "fisheye",
    ),
}
GROUND = GroundPlane.from_T_world_cam(downward_camera_pose(0.0, 0.0, 2.5))
ARENA = (-1.5, -1.5, 1.5, 1.5)
BOXES = [
    Box(-0.5, 0.3, 0.3, 1.4),
    Box(0.4, -0.6, 0.4, 0.3, yaw=0.5),
    Box(0.5, 0.8, 0.5, 0.25),
    Box(-0.9, -0.9, 0.25, 0.25),
]
WALL = [*BOXES, Box(0.0, 0.0, 0.2, 3.2)]


def scene(boxes: list[Box]) -> OverheadScene:
    return OverheadScene(
        boxes=boxes,
        markers=[FlatMarker(0, -1.2, -0.2, 0.3, z=0.192), FlatMarker(1, 1.2, 0.2, 2.0)],
        discs=[Disc(-1.2, -0.2, 0.105, 0.192)],
        floor_extent=ARENA,
        noise_sigma=2.0,
    )


def dijkstra_reference(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> float:
    """The same graph (8-connected, no corner cutting) for scipy's compiled Dijkstra."""
    rows, cols = blocked.shape
    free = ~blocked
    idx = np.arange(rows * cols).reshape(rows, cols)
    src, dst, wgt = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        a = free[r0:r1, c0:c1] & free[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        if dr and dc:  # both orthogonal cells free
            a &= free[r0 + dr : r1 + dr, c0:c1] & free[r0:r1, c0 + dc : c1 + dc]
        s = idx[r0:r1, c0:c1][a]
        t = idx[r0 + dr : r1 + dr, c0 + dc : c1 + dc][a]
        w = math.sqrt(2.0) if dr and dc else 1.0
        src += [s, t]
        dst += [t, s]
        wgt += [np.full(s.size, w)] * 2
    g = coo_matrix(
        (np.concatenate(wgt), (np.concatenate(src), np.concatenate(dst))),
        shape=(rows * cols,) * 2,
    ).tocsr()
    d = dijkstra(g, indices=int(idx[start]), min_only=True)
    return float(d[idx[goal]])


def measure(
    cam_name: str,
    cam: CameraModel,
    image: np.ndarray,
    wall: np.ndarray,
    label: str,
    kw: dict[str, Any],
    reps: int,
) -> None:
    # The synthetic robot: marker centred on a 0.192 m body (not the Burger's mount).
    kw = {"robot_marker_height": 0.192, "robot_marker_offset": (0.0, 0.0), **kw}
    m = OverheadMapper(cam, ground=GROUND, bounds=ARENA, **kw)  # type: ignore[arg-type]
    arena = m.build(image)
    plan = m.plan(arena)
    assert plan.ok, plan.reason
    grid = arena.grid
    assert grid is not None and arena.robot is not None and arena.target is not None
    view = m.undistort(image)
    dets = m.detector.detect(view)
    excl = m.exclusions(dets, GROUND, arena.robot)
    mask = arena.obstacles
    if "cell_m" in kw:

        def to_grid() -> Any:
            return grid_from_ground(
                mask, m.view, GROUND, m.cell_m or 0.05, m.inflation_m, ARENA, m._valid
            )
    else:

        def to_grid() -> Any:
            return grid_from_image_mask(mask, m.view, GROUND, m.cell_px, m.inflation_m, m._valid)

    s = tuple(int(v) for v in grid.ground_to_cell(arena.robot.xy)[0])
    g = tuple(int(v) for v in grid.ground_to_cell(arena.target.xy)[0])
    start, goal = (s[0], s[1]), (g[0], g[1])
    blocked = grid.blocked.copy()
    blocked[start] = False
    path = astar(blocked, start, goal)
    assert path is not None
    wall_mapper = OverheadMapper(cam, ground=GROUND, bounds=ARENA, **kw)  # type: ignore[arg-type]
    failed = wall_mapper.plan(wall_mapper.build(wall))
    assert not failed.ok and failed.failure is PlanFailure.NO_PATH, failed.reason
    wall_arena = wall_mapper.build(wall)
    # every stage in every round, the order rotating: one machine state for all ratios
    t = interleaved_ms({
        "und": lambda: m.undistort(image), "det": lambda: m.detector.detect(view),
        "mask": lambda: obstacle_mask(view, m.hsv, excl), "grid": to_grid,
        "map": lambda: m.build(image), "astar": lambda: astar(blocked, start, goal),
        "short": lambda: shorten_path(path, blocked), "plan": lambda: m.plan(arena),
        "dij": lambda: dijkstra_reference(blocked, start, goal),
        "fail": lambda: wall_mapper.plan(wall_mapper.build(wall)),
        "fail_plan": lambda: wall_mapper.plan(wall_arena),
    }, reps)  # fmt: skip
    t_und, t_det, t_mask, t_grid, t_map = t["und"], t["det"], t["mask"], t["grid"], t["map"]
    t_astar, t_short, t_plan, t_dij = t["astar"], t["short"], t["plan"], t["dij"]
    t_fail, t_fail_plan = t["fail"], t["fail_plan"]
    rows, cols = grid.shape
    print(
        f"{cam_name:8} {label:>11} {rows:>4}x{cols:<4} | {t_und:6.1f} {t_det:6.1f} "
        f"{t_mask:6.1f} {t_grid:6.1f} {t_map:6.1f} | {t_astar:6.2f} {t_short:6.2f} "
        f"{t_plan:6.2f} | {t_astar / t_map:6.3f} {t_dij:8.2f} {t_astar / t_dij:6.2f} | "
        f"{t_fail:7.1f} {t_fail_plan:6.2f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=15)
    args = ap.parse_args()
    print(fix_threads(1))
    print(f"1280x960 overhead image, camera 2.5 m above a 3x3 m arena; median of {args.reps}, "
          "all stages interleaved in every round")  # fmt: skip
    header = (
        f"{'camera':8} {'grid':>11} {'cells':>9} | {'undist':>6} {'detect':>6} {'mask':>6} "
        f"{'grid':>6} {'MAP':>6} | {'A*':>6} {'short':>6} {'PLAN':>6} | {'A*/map':>6} "
        f"{'dijkstra':>8} {'A*/dij':>6} | {'no-path':>7} {'(plan)':>6}"
    )
    print(header)
    print("-" * len(header))
    for cam_name, cam in CAMERAS.items():
        image = render_overhead(scene(BOXES), cam, GROUND)
        wall = render_overhead(scene(WALL), cam, GROUND)
        for label, kw in (
            ("40 px", {"cell_px": 40}),
            ("5 cm", {"cell_m": 0.05}),
            ("2 cm", {"cell_m": 0.02}),
        ):
            measure(cam_name, cam, image, wall, label, kw, args.reps)
    print(
        "ms; MAP = OverheadMapper.build (all mapping stages), PLAN = plan() (A* + "
        "shortening + conversions); no-path = build + plan of the walled layout until FAILED, (plan) = its plan() alone"
    )


if __name__ == "__main__":
    main()
