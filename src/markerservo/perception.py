"""Image -> Observation: detect, estimate poses, express them in base_link.

Pure and synchronous: the simulator, the ROS nodes and the CLI all call this.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.coplanar import CoplanarConfig, resolve
from markerservo.errors import MarkerServoError
from markerservo.markers import DEFAULT_DICTIONARY, ColorOrder, Detection, Detector
from markerservo.messages import MarkerObservation, Observation, Odometry
from markerservo.pose import DEFAULT_T_BASE_CAM, MarkerPose, MarkerSizes, estimate_pose
from markerservo.roi_tracking import RoiConfig, RoiState, detect_roi


def to_observation(
    pose: MarkerPose, camera: CameraModel, T_base_cam: NDArray[Any], stamp: float
) -> MarkerObservation:
    det = pose.detection
    return MarkerObservation(
        id=det.id,
        dictionary=det.dictionary,
        corners=det.corners,
        corners_normalized=camera.undistort_points(det.corners),
        T_cam_marker=pose.T_cam_marker,
        T_base_marker=np.asarray(T_base_cam) @ pose.T_cam_marker,
        size=pose.size,
        reprojection_error_px=pose.reprojection_error_px,
        stamp=stamp,
        ambiguity=pose.ambiguity,
        T_cam_marker_alternative=pose.alternative,
    )


@dataclass(frozen=True, eq=False)
class Percept:
    """One frame's perception: the behaviour's Observation plus what the overlay draws."""

    observation: Observation
    detections: list[Detection]
    poses: list[MarkerPose]


@dataclass
class Perception:
    """Detector + camera + marker sizes + camera mounting, as one callable.

    ``roi``: detect only around the last frame's markers, with full-frame passes
    (``markerservo.roi_tracking``; None: every frame whole). Its state lives in
    ``roi_state``: one Perception per image stream."""

    camera: CameraModel
    detector: Detector = field(default_factory=lambda: Detector(DEFAULT_DICTIONARY))
    sizes: MarkerSizes = field(default_factory=MarkerSizes)
    T_base_cam: NDArray[np.float64] = field(default_factory=lambda: DEFAULT_T_BASE_CAM.copy())
    max_reprojection_error_px: float = 3.0
    coplanar: CoplanarConfig = field(default_factory=CoplanarConfig)
    roi: RoiConfig | None = None
    roi_state: RoiState = field(default_factory=RoiState)

    def poses(self, detections: Sequence[Detection]) -> list[MarkerPose]:
        """Poses for detections; degenerate or NaN ones are dropped, never passed on. The
        markers of the frame then choose each other's IPPE branch and share plane normals
        (``markerservo.coplanar``; ``coplanar=CoplanarConfig(enabled=False)`` turns it off)."""
        out = []
        for d in detections:
            try:
                p = estimate_pose(d, self.camera, self.sizes.size_for(d.id))
            except MarkerServoError:
                continue
            if not np.all(np.isfinite(p.T_cam_marker)) or p.T_cam_marker[2, 3] <= 0:
                continue
            if (
                not math.isfinite(p.reprojection_error_px)
                or p.reprojection_error_px > self.max_reprojection_error_px
            ):
                continue
            out.append(p)
        return resolve(out, self.coplanar)

    def perceive(
        self,
        image: NDArray[Any],
        t: float,
        odometry: Odometry | None = None,
        color: ColorOrder = "bgr",
    ) -> Percept:
        """Detect, estimate poses and build the behaviour's Observation for one frame."""
        if self.roi is not None and self.roi.enabled:
            detections = detect_roi(
                self.detector, self.roi_state, self.roi, image, color, self.camera
            )
        else:
            detections = self.detector.detect(image, color, self.camera)
        poses = self.poses(detections)
        markers = tuple(to_observation(p, self.camera, self.T_base_cam, t) for p in poses)
        obs = Observation(
            t=t, markers=markers, odometry=odometry, camera=self.camera, T_base_cam=self.T_base_cam
        )
        return Percept(obs, detections, poses)

    def observe(
        self,
        image: NDArray[Any],
        t: float,
        odometry: Odometry | None = None,
        color: ColorOrder = "bgr",
    ) -> tuple[Observation, list[Detection]]:
        p = self.perceive(image, t, odometry, color)
        return p.observation, p.detections
