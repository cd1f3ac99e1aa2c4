"""``map.png``: the undistorted view with the grid, obstacles, inflation, path and poses."""

from __future__ import annotations

import math
import textwrap
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.draw import BLUE, GREEN, RED, WHITE, YELLOW, as_bgr, put_text
from markerservo.planning.mapping import ArenaMap, GroundPose, PlanResult

ORANGE = (0, 140, 255)
MAGENTA = (255, 0, 255)


def _pt(p: NDArray[Any]) -> tuple[int, int]:
    return round(float(p[0])), round(float(p[1]))


def _fill_cells(
    img: NDArray[np.uint8],
    lattice: NDArray[Any],
    cells: NDArray[Any],
    color: tuple[int, int, int],
    alpha: float,
) -> None:
    if len(cells) == 0:
        return
    layer = img.copy()
    for r, c in cells:
        q = lattice[[r, r, r + 1, r + 1], [c, c + 1, c + 1, c]]
        if np.all(np.isfinite(q)):
            cv2.fillConvexPoly(layer, np.round(q).astype(np.int32), color)
    cv2.addWeighted(layer, alpha, img, 1 - alpha, 0, dst=img)


def _draw_pose(
    img: NDArray[np.uint8],
    arena: ArenaMap,
    pose: GroundPose,
    color: tuple[int, int, int],
    label: str,
    radius: float,
) -> None:
    g = arena.ground
    if g is None:
        return
    a = np.linspace(0, 2 * math.pi, 36)
    ring = np.column_stack([pose.x + radius * np.cos(a), pose.y + radius * np.sin(a)])
    px = g.ground_to_pixel(ring, arena.camera)
    if np.all(np.isfinite(px)):
        cv2.polylines(
            img, [np.round(px).astype(np.int32).reshape(-1, 1, 2)], True, color, 2, cv2.LINE_AA
        )
    ends = np.array(
        [
            [pose.x, pose.y],
            [
                pose.x + 1.5 * radius * math.cos(pose.theta),
                pose.y + 1.5 * radius * math.sin(pose.theta),
            ],
        ]
    )
    e = g.ground_to_pixel(ends, arena.camera)
    if np.all(np.isfinite(e)):
        cv2.arrowedLine(img, _pt(e[0]), _pt(e[1]), color, 2, cv2.LINE_AA, tipLength=0.3)
        put_text(
            img,
            f"{label} ({pose.x:.2f}, {pose.y:.2f}) {math.degrees(pose.theta):.0f} deg",
            (_pt(e[0])[0] + 8, _pt(e[0])[1] - 8),
            0.45,
            color,
        )


def draw_map(
    arena: ArenaMap, plan: PlanResult | None = None, driven_path: NDArray[Any] | None = None
) -> NDArray[np.uint8]:
    """BGR overlay: grid lines, obstacle cells (red), inflated cells (translucent orange),
    unseen cells (dark), the A* cells, way points, robot and target with headings, and the
    driven path (Nx2 floor metres) if given."""
    img = as_bgr(arena.image)
    grid = arena.grid
    if grid is not None:
        lattice = grid.corner_lattice_px()
        _fill_cells(img, lattice, np.argwhere(grid.unknown), (30, 30, 30), 0.5)
        _fill_cells(img, lattice, np.argwhere(grid.inflated), ORANGE, 0.3)
        _fill_cells(img, lattice, np.argwhere(grid.occupied & ~grid.unknown), RED, 0.45)
        rows, cols = grid.shape
        spacing = np.nanmedian(np.linalg.norm(np.diff(lattice, axis=1), axis=-1))
        if spacing >= 8:  # grid lines only where they are still readable
            lines = [lattice[r] for r in range(rows + 1)] + [lattice[:, c] for c in range(cols + 1)]
            for line in lines:
                pts = line[np.all(np.isfinite(line), axis=1)]
                if len(pts) >= 2:
                    poly = np.round(pts).astype(np.int32).reshape(-1, 1, 2)
                    cv2.polylines(img, [poly], False, (90, 90, 90), 1)
    if plan is not None and plan.ok and grid is not None:
        cells_px = grid.cell_to_px(plan.path_cells)
        for p in cells_px:
            if np.all(np.isfinite(p)):
                cv2.circle(img, _pt(p), 2, YELLOW, -1)
        if arena.robot is not None:
            start = (
                arena.ground.ground_to_pixel(arena.robot.xy[None, :], arena.camera)
                if arena.ground
                else None
            )
            line = np.vstack([start, plan.waypoints_px]) if start is not None else plan.waypoints_px
            line = line[np.all(np.isfinite(line), axis=1)]
            cv2.polylines(
                img,
                [np.round(line).astype(np.int32).reshape(-1, 1, 2)],
                False,
                GREEN,
                2,
                cv2.LINE_AA,
            )
        for i, p in enumerate(plan.waypoints_px):
            if np.all(np.isfinite(p)):
                cv2.circle(img, _pt(p), 6, GREEN, 2, cv2.LINE_AA)
                put_text(img, str(i + 1), (_pt(p)[0] + 7, _pt(p)[1] + 14), 0.45, GREEN)
    if driven_path is not None and arena.ground is not None and len(driven_path) >= 2:
        px = arena.ground.ground_to_pixel(np.asarray(driven_path, dtype=np.float64), arena.camera)
        px = px[np.all(np.isfinite(px), axis=1)]
        cv2.polylines(
            img, [np.round(px).astype(np.int32).reshape(-1, 1, 2)], False, MAGENTA, 2, cv2.LINE_AA
        )
    if arena.robot is not None:
        _draw_pose(img, arena, arena.robot, BLUE, f"robot {arena.robot_id}", arena.robot_radius)
    if arena.target is not None:
        _draw_pose(img, arena, arena.target, YELLOW, f"target {arena.target_id}", 0.08)
    status = (
        "no plan"
        if plan is None
        else (
            f"path {plan.length_m:.2f} m, {len(plan.waypoints_px)} way points"
            if plan.ok
            else f"FAILED: {plan.reason}"
        )
    )
    color = WHITE if plan is None or plan.ok else RED
    chars = max(20, int(img.shape[1] / 10))  # about what fits across at this text size
    for i, line in enumerate(textwrap.wrap(status, chars)):
        put_text(img, line, (8, 20 + 20 * i), 0.5, color)
    return img
