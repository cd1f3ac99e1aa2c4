"""Shared pieces of the bench suites: the robot camera, marker placement, rendering, errors.

Frames come from the simulator's renderer (``markerservo.sim.render``): exact planar
projection and the scene's image effects, so every suite sees what a closed-loop run sees.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.pose import angle_between, rot_x, rot_y, rot_z, se3
from markerservo.sim.render import Effects, apply_effects, marker_corners, render_marker

Mat = NDArray[np.float64]
Image = NDArray[np.uint8]

# The seed's TurtleBot3 Raspberry Pi camera v2 (scenes/chase.yaml): 640x480, 62.2° hfov.
HFOV_DEG = 62.2
R_FACE = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])  # marker faces camera
REAL_PHOTOS = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "real" / "apriltag"


def robot_camera(width: int = 640, height: int = 480) -> CameraModel:
    return CameraModel.from_fov(width, height, HFOV_DEG)


def facing_pose(
    x: float, y: float, z: float, yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0
) -> Mat:
    """T_cam_marker: marker at optical (x, y, z) facing the camera, turned by ``yaw`` about
    its vertical axis (the viewing angle), ``pitch`` about its x axis, ``roll`` in-plane."""
    return se3(R_FACE @ rot_y(yaw) @ rot_x(pitch) @ rot_z(roll), [x, y, z])


def render(
    camera: CameraModel,
    T_cam_marker: Mat,
    marker_id: int,
    size: float,
    dictionary: str = "DICT_5X5_250",
    effects: Effects | None = None,
    rng: np.random.Generator | None = None,
) -> Image:
    img = render_marker(camera, T_cam_marker, marker_id, size, dictionary)
    return apply_effects(img, effects, rng)


def render_blurred(
    camera: CameraModel,
    T_cam_marker: Mat,
    velocity_px: float,
    exposure_s: float,
    marker_id: int,
    size: float,
    samples: int = 6,
    dictionary: str = "DICT_5X5_250",
) -> Image:
    """Motion blur as the simulator makes it: the average of renders over the exposure, the
    marker sliding sideways at ``velocity_px`` px/s (converted at the marker's depth)."""
    z = float(T_cam_marker[2, 3])
    v_m = velocity_px * z / camera.fx
    acc: NDArray[np.float64] | None = None
    for k in range(samples):
        dt = exposure_s * ((k + 0.5) / samples - 0.5)
        T = T_cam_marker.copy()
        T[0, 3] += v_m * dt
        img = render_marker(camera, T, marker_id, size, dictionary).astype(np.float64)
        acc = img if acc is None else acc + img
    assert acc is not None
    return np.asarray(np.round(acc / samples), dtype=np.uint8)


def true_corners(camera: CameraModel, T_cam_marker: Mat, size: float) -> Mat:
    return marker_corners(camera, T_cam_marker, size)


def position_error(T_est: Mat, T_true: Mat) -> float:
    return float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3]))


def orientation_error(T_est: Mat, T_true: Mat) -> float:
    return angle_between(T_est[:3, :3], T_true[:3, :3])


def nanmedian(a: list[float]) -> float:
    v = [x for x in a if math.isfinite(x)]
    return float(np.median(v)) if v else math.nan


def nanpct(a: list[float], q: float) -> float:
    v = [x for x in a if math.isfinite(x)]
    return float(np.percentile(v, q)) if v else math.nan
