"""The data that flows between layers: observations in, commands out (docs/design.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel

Mat = NDArray[np.float64]
GripperAction = Literal["open", "close"]


@dataclass(frozen=True)
class Command:
    """Body velocity in base_link (REP-103): v forward (m/s), vy left (m/s), w yaw rate (rad/s).

    ``gripper`` asks a robot with a gripper to open or close it (None: leave as is).
    """

    v: float = 0.0
    vy: float = 0.0
    w: float = 0.0
    gripper: GripperAction | None = None

    @staticmethod
    def stop(gripper: GripperAction | None = None) -> Command:
        return Command(0.0, 0.0, 0.0, gripper)

    def is_finite(self) -> bool:
        return all(math.isfinite(x) for x in (self.v, self.vy, self.w))

    def with_gripper(self, gripper: GripperAction | None) -> Command:
        return replace(self, gripper=gripper)


@dataclass(frozen=True)
class Odometry:
    """Planar pose of base_link in the odometry frame, and its velocity in base_link."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    v: float = 0.0
    vy: float = 0.0
    w: float = 0.0
    stamp: float = 0.0


@dataclass(frozen=True, eq=False)
class MarkerObservation:
    """A marker seen at ``stamp``: pixels, pose in the camera and in the robot frame."""

    id: int
    dictionary: str
    corners: Mat  # 4x2 pixels, TL TR BR BL
    corners_normalized: Mat  # 4x2 undistorted normalised coordinates (x/z, y/z)
    T_cam_marker: Mat
    T_base_marker: Mat
    size: float
    reprojection_error_px: float
    stamp: float
    ambiguity: float = 0.0
    confidence: float = 1.0
    # IPPE's other solution of the planar ambiguity (None: unknown); the tracker uses it
    # to keep the solution consistent with the track when the best one flips.
    T_cam_marker_alternative: Mat | None = None

    @property
    def x_R(self) -> float:
        """Seed 000 eq. (2) in general form: forward distance in base_link."""
        return float(self.T_base_marker[0, 3])

    @property
    def y_R(self) -> float:
        """Seed 000 eq. (3) in general form: lateral offset in base_link (left positive)."""
        return float(self.T_base_marker[1, 3])

    @property
    def bearing(self) -> float:
        """Seed 000 eq. (4): e_theta = atan2(y_R, x_R)."""
        return math.atan2(self.y_R, self.x_R)

    @property
    def distance(self) -> float:
        """Distance camera -> marker centre (m)."""
        return float(np.linalg.norm(self.T_cam_marker[:3, 3]))

    @property
    def center(self) -> Mat:
        return np.asarray(self.corners.mean(axis=0))


@dataclass(frozen=True, eq=False)
class Observation:
    """Everything a behaviour may look at for one control step. Never ground truth."""

    t: float
    markers: tuple[MarkerObservation, ...] = ()
    odometry: Odometry | None = None
    camera: CameraModel | None = None
    T_base_cam: Mat = field(default_factory=lambda: np.eye(4))
    image_seen: bool = True  # False when no new frame arrived this step
    # The frame itself (BGR), for behaviours that map from it (overhead navigation); None
    # unless the behaviour asks for it (the runner fills it when ``needs_image`` is set).
    image: NDArray[np.uint8] | None = None

    def find(self, marker_id: int) -> MarkerObservation | None:
        for m in self.markers:
            if m.id == marker_id:
                return m
        return None

    def nearest(self, ids: set[int] | frozenset[int] | None = None) -> MarkerObservation | None:
        cands = [m for m in self.markers if ids is None or m.id in ids]
        return min(cands, key=lambda m: m.distance) if cands else None
