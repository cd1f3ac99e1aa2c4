"""Observations built from known poses (no images): for tests, benchmarks and dry runs."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.messages import MarkerObservation, Observation, Odometry
from markerservo.pose import DEFAULT_T_BASE_CAM, marker_object_points

DEFAULT_CAMERA = CameraModel.from_fov(640, 480, 62.2)  # a Raspberry Pi camera v2-like view


def marker_observation(
    marker_id: int,
    T_cam_marker: NDArray[np.float64],
    T_base_cam: NDArray[np.float64] = DEFAULT_T_BASE_CAM,
    size: float = 0.05,
    camera: CameraModel = DEFAULT_CAMERA,
    stamp: float = 0.0,
    dictionary: str = "DICT_5X5_250",
) -> MarkerObservation:
    """The MarkerObservation a perfect detector would report for a marker at T_cam_marker."""
    T = np.asarray(T_cam_marker, dtype=np.float64)
    obj = marker_object_points(size)
    cam = (T[:3, :3] @ obj.T).T + T[:3, 3]
    xy = cam[:, :2] / cam[:, 2:3]
    return MarkerObservation(
        id=marker_id,
        dictionary=dictionary,
        corners=camera.project(cam),
        corners_normalized=xy,
        T_cam_marker=T,
        T_base_marker=np.asarray(T_base_cam, dtype=np.float64) @ T,
        size=size,
        reprojection_error_px=0.0,
        stamp=stamp,
    )


def observation(
    t: float,
    markers: dict[int, NDArray[np.float64]] | None = None,
    T_base_cam: NDArray[np.float64] = DEFAULT_T_BASE_CAM,
    odometry: Odometry | None = None,
    size: float = 0.05,
    image_seen: bool = True,
    camera: CameraModel = DEFAULT_CAMERA,
) -> Observation:
    """An Observation at time ``t`` with markers {id: T_cam_marker} (none: nothing seen)."""
    ms = tuple(
        marker_observation(i, T, T_base_cam, size, camera, t) for i, T in (markers or {}).items()
    )
    return Observation(t, ms, odometry, camera, np.asarray(T_base_cam), image_seen)
