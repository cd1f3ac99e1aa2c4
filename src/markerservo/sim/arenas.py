"""Random overhead arenas (seed 002): red boxes at random in the ``overhead_arena`` scene.

``random_layout(seed)`` places boxes at random with the robot's start and the target kept
clear, and keeps only layouts that have a path on a ground-truth occupancy grid: the floor
each box covers *as the overhead camera sees it* (its footprint plus the part of the floor
its top and sides hide, the polygon the box casts from the camera centre onto the floor),
inflated by the robot's radius, a margin and some slack, searched with the planner's A*.
``wall_layout(seed)`` is a row of boxes across the arena: no path. ``ArenaLayout.scene()``
is the checked ``Scene`` (or ``scene_dict()`` its YAML form) for ``World``.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.behaviors.overhead_nav import OverheadNavParams
from markerservo.errors import MarkerServoError
from markerservo.planning.astar import astar
from markerservo.sim.scene import Scene, read_scene_dict, resolve_scene, validate

BASE_SCENE = "overhead_arena"
ARENA = (-1.0, -0.75, 1.0, 0.75)  # the room of overhead_arena (x0, y0, x1, y1), m
WALL_HALF_THICKNESS = 0.025  # the room walls are 5 cm thick, centred on the room's edge
BOX_HEIGHT = 0.2
_NAV = OverheadNavParams()
# overhead-nav's inflation: the Burger's radius + its margin (0.155 m).
NAV_INFLATION_M = _NAV.robot_radius + _NAV.margin
_RASTER_M = 0.01


@dataclass(frozen=True)
class Box:
    """An upright box: footprint centre (m), size (m), yaw (rad)."""

    cx: float
    cy: float
    sx: float
    sy: float
    yaw: float = 0.0
    height: float = BOX_HEIGHT

    def corners(self) -> NDArray[np.float64]:
        """4x2 footprint corners (world x, y)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        loc = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * [self.sx / 2, self.sy / 2]
        return np.asarray(loc @ np.array([[c, s], [-s, c]]) + [self.cx, self.cy])

    def seen_polygon(self, camera_xyz: NDArray[Any]) -> NDArray[np.float64]:
        """The floor the box covers or hides from a camera at ``camera_xyz``: the convex
        hull of its footprint and its top corners projected from the camera onto z = 0."""
        cam = np.asarray(camera_xyz, dtype=np.float64)
        base = self.corners()
        h = self.height
        if cam[2] <= h:
            raise MarkerServoError("the camera must be above the boxes")
        k = cam[2] / (cam[2] - h)  # similar triangles: a point at height h lands k x farther
        top = cam[:2] + (base - cam[:2]) * k
        pts = np.vstack([base, top]).astype(np.float32)
        return np.asarray(cv2.convexHull(pts).reshape(-1, 2), dtype=np.float64)


@dataclass(frozen=True)
class ArenaLayout:
    """Robot start (x, y, theta), target (x, y, heading) and boxes of one arena."""

    start: tuple[float, float, float]
    target: tuple[float, float, float]
    boxes: tuple[Box, ...]
    seed: int = 0

    def scene_dict(
        self, overhead_fps: float | None = None, front_camera: bool = False
    ) -> dict[str, Any]:
        """The ``overhead_arena`` scene with this layout (a YAML-able mapping).

        ``overhead_fps`` sets the overhead camera's rate; ``front_camera=False`` drops the
        robot's own front camera, which overhead navigation does not use (faster).
        """
        data = copy.deepcopy(read_scene_dict(resolve_scene(BASE_SCENE)))
        data["name"] = f"overhead_arena_random_{self.seed}"
        data["obstacles"] = {
            f"box_{i}": {
                "center": [round(b.cx, 4), round(b.cy, 4)],
                "size": [round(b.sx, 4), round(b.sy, 4), b.height],
                "yaw_deg": round(math.degrees(b.yaw), 3),
                "color": "red",
            }
            for i, b in enumerate(self.boxes)
        }
        x, y, th = self.start
        data["robots"]["tb3"]["pose"] = [round(x, 4), round(y, 4), round(math.degrees(th), 3)]
        for m in data["markers"]:
            if m.get("id") == 1:
                tx, ty, tth = self.target
                m["flat"] = {
                    "x": round(tx, 4),
                    "y": round(ty, 4),
                    "z": 0.0005,
                    "heading_deg": round(math.degrees(tth), 3),
                }
        if overhead_fps is not None:
            data["cameras"]["overhead"]["fps"] = float(overhead_fps)
        if not front_camera:
            data["cameras"] = {k: v for k, v in data["cameras"].items() if "robot" not in v}
        return data

    def scene(self, overhead_fps: float | None = None, front_camera: bool = False) -> Scene:
        return validate(
            self.scene_dict(overhead_fps, front_camera), source=f"{BASE_SCENE}[seed {self.seed}]"
        )

    def clearance_map(self, camera_xyz: NDArray[Any] | None = None) -> NDArray[np.float64]:
        """Floor distance (m) from each 1 cm raster pixel over ``ARENA`` to the nearest box
        as the camera sees it (``Box.seen_polygon``) or to a room wall's face; row 0 is
        y = y1 (north up), like a ground grid."""
        cam = _camera_xyz() if camera_xyz is None else np.asarray(camera_xyz, float)
        x0, y0, x1, y1 = ARENA
        cols, rows = round((x1 - x0) / _RASTER_M), round((y1 - y0) / _RASTER_M)
        free = np.full((rows, cols), 255, np.uint8)
        for b in self.boxes:
            poly = b.seen_polygon(cam)
            px = np.column_stack([(poly[:, 0] - x0) / _RASTER_M, (y1 - poly[:, 1]) / _RASTER_M])
            cv2.fillConvexPoly(free, np.round(px - 0.5).astype(np.int32), 0)
        d = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * _RASTER_M
        yy, xx = np.mgrid[0:rows, 0:cols]
        wx = x0 + (xx + 0.5) * _RASTER_M
        wy = y1 - (yy + 0.5) * _RASTER_M
        wall = np.minimum.reduce([wx - x0, x1 - wx, wy - y0, y1 - wy]) - WALL_HALF_THICKNESS
        return np.asarray(np.minimum(d, wall), np.float64)

    def clearance_at(self, x: float, y: float) -> float:
        """``clearance_map`` at one floor point."""
        x0, _, _, y1 = ARENA
        cm = self.clearance_map()
        r = min(max(int((y1 - y) / _RASTER_M), 0), cm.shape[0] - 1)
        c = min(max(int((x - x0) / _RASTER_M), 0), cm.shape[1] - 1)
        return float(cm[r, c])

    def path_exists(self, inflation_m: float) -> bool:
        """Whether a robot centre kept ``inflation_m`` from every box (as seen) and wall can
        go from the start to the target: A* on the 1 cm truth raster."""
        blocked = self.clearance_map() < inflation_m
        x0, _, _, y1 = ARENA
        cells = []
        for x, y in (self.start[:2], self.target[:2]):
            cells.append((int((y1 - y) / _RASTER_M), int((x - x0) / _RASTER_M)))
        if blocked[cells[0]] or blocked[cells[1]]:
            return False
        # 4 cm cells keep the pure-Python search fast; a cell is free only if all of it is.
        k = 4
        rows, cols = blocked.shape[0] // k, blocked.shape[1] // k
        coarse = np.asarray(
            blocked[: rows * k, : cols * k].reshape(rows, k, cols, k).any(axis=(1, 3)), dtype=bool
        )
        s = (min(cells[0][0] // k, rows - 1), min(cells[0][1] // k, cols - 1))
        g = (min(cells[1][0] // k, rows - 1), min(cells[1][1] // k, cols - 1))
        coarse[s] = coarse[g] = False
        return astar(coarse, s, g) is not None


def _camera_xyz() -> NDArray[np.float64]:
    cam = read_scene_dict(resolve_scene(BASE_SCENE))["cameras"]["overhead"]
    return np.asarray(cam["position"], dtype=np.float64)


def random_layout(
    seed: int,
    n_boxes: tuple[int, int] = (3, 6),
    box_size: tuple[float, float] = (0.12, 0.25),
    inflation_m: float = NAV_INFLATION_M,
    slack_m: float = 0.03,
    min_trip_m: float = 1.0,
    max_tries: int = 2000,
) -> ArenaLayout:
    """A random arena with a path, the same for the same ``seed``.

    Start and target are drawn anywhere a robot fits (``inflation_m`` + ``slack_m`` from
    the walls), at least ``min_trip_m`` apart, with random headings; then ``n_boxes``
    (inclusive range) boxes of random size and yaw, none closer than ``inflation_m`` +
    ``slack_m`` (as seen) to the start or the target. A layout is kept when a path exists
    with ``inflation_m`` + ``slack_m`` clearance (the slack covers mapping and planning
    differences from the truth), else it is drawn again.
    """
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = ARENA
    keep = inflation_m + slack_m
    inner = keep + WALL_HALF_THICKNESS
    cam = _camera_xyz()
    for _ in range(max_tries):
        sx, sy = rng.uniform(x0 + inner, x1 - inner), rng.uniform(y0 + inner, y1 - inner)
        tx, ty = rng.uniform(x0 + inner, x1 - inner), rng.uniform(y0 + inner, y1 - inner)
        if math.hypot(tx - sx, ty - sy) < min_trip_m:
            continue
        boxes: list[Box] = []
        n = int(rng.integers(n_boxes[0], n_boxes[1] + 1))
        for _ in range(50 * n):
            if len(boxes) == n:
                break
            b = Box(
                float(rng.uniform(x0 + 0.1, x1 - 0.1)),
                float(rng.uniform(y0 + 0.1, y1 - 0.1)),
                float(rng.uniform(*box_size)),
                float(rng.uniform(*box_size)),
                float(rng.uniform(0.0, math.pi / 2)),
            )
            if _poly_distance(b.seen_polygon(cam), (sx, sy)) < keep:
                continue
            if _poly_distance(b.seen_polygon(cam), (tx, ty)) < keep:
                continue
            boxes.append(b)
        if len(boxes) < n:
            continue
        layout = ArenaLayout(
            (float(sx), float(sy), float(rng.uniform(-math.pi, math.pi))),
            (float(tx), float(ty), float(rng.uniform(-math.pi, math.pi))),
            tuple(boxes),
            seed,
        )
        if layout.path_exists(keep):
            return layout
    raise MarkerServoError(f"no random arena with a path found in {max_tries} tries (seed {seed})")


def wall_layout(seed: int = 0, box: float = 0.2) -> ArenaLayout:
    """Boxes side by side across the arena at a random x: the start is left of the row, the
    target right of it, and no path exists."""
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = ARENA
    wx = float(rng.uniform(-0.3, 0.3))
    n = math.ceil((y1 - y0) / box)
    ys = y0 + box / 2 + np.arange(n) * box
    boxes = tuple(Box(wx, float(y), box, box) for y in ys)
    start = (float(rng.uniform(x0 + 0.25, wx - 0.35)), float(rng.uniform(-0.4, 0.4)), 0.0)
    target = (float(rng.uniform(wx + 0.35, x1 - 0.25)), float(rng.uniform(-0.4, 0.4)), math.pi / 2)
    return ArenaLayout(start, target, boxes, seed)


def _poly_distance(poly: NDArray[Any], p: tuple[float, float]) -> float:
    """Distance from a point to a convex polygon (0 inside)."""
    d = cv2.pointPolygonTest(np.asarray(poly, np.float32).reshape(-1, 1, 2), p, True)
    return max(0.0, -float(d))
