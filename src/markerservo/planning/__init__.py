"""Seed 002: overhead mapping (ground plane, red obstacles, occupancy grid) and A* planning.

Pure library code: images and camera models in, maps and plans out. ``markerservo plan``
is the command-line shell around it.
"""

from markerservo.planning.astar import astar, line_of_sight, octile, shorten_path, supercover
from markerservo.planning.drawing import draw_map
from markerservo.planning.grid import (
    OccupancyGrid,
    grid_from_ground,
    grid_from_image_mask,
    ground_bounds,
)
from markerservo.planning.ground import GroundPlane
from markerservo.planning.mapping import (
    TURTLEBOT3_BURGER_HEIGHT,
    TURTLEBOT3_BURGER_RADIUS,
    ArenaMap,
    GroundPose,
    OverheadMapper,
    PlanResult,
    plan_path,
)
from markerservo.planning.obstacles import RED, HSVThresholds, hsv_mask, obstacle_mask

__all__ = [
    "RED",
    "TURTLEBOT3_BURGER_HEIGHT",
    "TURTLEBOT3_BURGER_RADIUS",
    "ArenaMap",
    "GroundPlane",
    "GroundPose",
    "HSVThresholds",
    "OccupancyGrid",
    "OverheadMapper",
    "PlanResult",
    "astar",
    "draw_map",
    "grid_from_ground",
    "grid_from_image_mask",
    "ground_bounds",
    "hsv_mask",
    "line_of_sight",
    "obstacle_mask",
    "octile",
    "plan_path",
    "shorten_path",
    "supercover",
]
