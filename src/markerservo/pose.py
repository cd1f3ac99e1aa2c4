"""Marker pose from corners (IPPE square), SE(3) helpers and optical -> robot frames.

Naming follows docs/design.md: ``T_a_b`` is the pose of frame b in frame a, so
``T_base_marker = T_base_cam @ T_cam_marker``. The marker frame is OpenCV's: origin at the
centre of the black square, x right, y up, z out of the printed face.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.errors import GeometryError, MarkerServoError
from markerservo.markers import Detection

Mat = NDArray[np.float64]

# base_link (x forward, y left, z up) <- optical (z forward, x right, y down), REP-103.
R_BASE_OPTICAL: Mat = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def se3(R: NDArray[Any] | None = None, t: NDArray[Any] | Sequence[float] | None = None) -> Mat:
    """4x4 homogeneous transform from a rotation matrix and a translation."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = np.asarray(t, dtype=np.float64).reshape(3)
    return T


def inv(T: NDArray[Any]) -> Mat:
    """Inverse of a rigid transform (R^T, -R^T t)."""
    R, t = T[:3, :3], T[:3, 3]
    return se3(R.T, -R.T @ t)


def rot_x(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def rot_z(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def from_rvec_tvec(rvec: NDArray[Any], tvec: NDArray[Any]) -> Mat:
    R, _ = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3))
    return se3(R, tvec)


def to_rvec_tvec(T: NDArray[Any]) -> tuple[Mat, Mat]:
    rvec, _ = cv2.Rodrigues(np.asarray(T[:3, :3], dtype=np.float64))
    return np.asarray(rvec, dtype=np.float64).reshape(3), np.asarray(
        T[:3, 3], dtype=np.float64
    ).copy()


def yaw_of(T: NDArray[Any]) -> float:
    """Heading of a planar pose: rotation about z of the x axis."""
    return math.atan2(float(T[1, 0]), float(T[0, 0]))


def angle_between(Ra: NDArray[Any], Rb: NDArray[Any]) -> float:
    """Geodesic angle (rad) between two rotation matrices."""
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, float(c))))


def wrap_angle(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def forward_camera(x: float = 0.0, y: float = 0.0, z: float = 0.0, pitch: float = 0.0) -> Mat:
    """T_base_cam of a forward-looking camera at (x, y, z) on the base, pitched down by ``pitch``.

    With all zeros it is the camera at the base origin for which seed 000's
    x_R = t_z, y_R = -t_x holds exactly.
    """
    return se3(rot_y(pitch) @ R_BASE_OPTICAL, [x, y, z])


DEFAULT_T_BASE_CAM: Mat = forward_camera()


@dataclass(frozen=True)
class MarkerSizes:
    """Marker edge length (m) by id: a default, exact overrides, then inclusive id ranges.

    The size is the edge of the black square (the marker's outer black border), not the
    printed paper with its white quiet zone: see docs/marker_size.png.
    """

    default: float = 0.05
    by_id: Mapping[int, float] = field(default_factory=dict)
    ranges: Sequence[tuple[int, int, float]] = ()

    def __post_init__(self) -> None:
        sizes = [self.default, *self.by_id.values(), *(r[2] for r in self.ranges)]
        for s in sizes:
            if not (isinstance(s, int | float) and math.isfinite(s) and s > 0):
                raise MarkerServoError(
                    f"marker size must be a positive number of metres, got {s!r}"
                )

    def size_for(self, marker_id: int) -> float:
        if marker_id in self.by_id:
            return float(self.by_id[marker_id])
        for lo, hi, s in self.ranges:
            if lo <= marker_id <= hi:
                return float(s)
        return float(self.default)

    @classmethod
    def with_overrides(cls, default: float, overrides: str = "") -> MarkerSizes:
        """A default size plus an override spec ('74=0.15,55-57=0.04'); a bare number in the
        spec replaces the default (how the ROS nodes' marker_size/marker_sizes combine)."""
        return cls.parse(f"{default!r},{overrides}" if overrides else default)

    @classmethod
    def parse(cls, spec: str | float) -> MarkerSizes:
        """'0.1' or '0.1,74=0.15,55-57=0.04' (metres)."""
        if isinstance(spec, int | float):
            return cls(float(spec))
        default: float | None = None
        by_id: dict[int, float] = {}
        ranges: list[tuple[int, int, float]] = []
        try:
            for part in (p.strip() for p in spec.split(",") if p.strip()):
                if "=" not in part:
                    default = float(part)
                    continue
                key, val = part.split("=", 1)
                if "-" in key:
                    lo, hi = key.split("-", 1)
                    ranges.append((int(lo), int(hi), float(val)))
                else:
                    by_id[int(key)] = float(val)
        except ValueError as exc:
            raise MarkerServoError(
                f"cannot read marker sizes {spec!r}; write e.g. '0.1' or '0.1,74=0.15,55-57=0.04'"
            ) from exc
        return cls(0.05 if default is None else default, by_id, tuple(ranges))


def marker_object_points(size: float) -> Mat:
    """Corners in the marker frame, TL, TR, BR, BL (OpenCV's IPPE-square order)."""
    h = size / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


@dataclass(frozen=True, eq=False)
class MarkerPose:
    """A detection with its pose. ``alternative`` is IPPE's other (ambiguous) solution.

    ``choice`` says how the pose was picked between the two: ``"reprojection"`` (the better
    fit) or ``"coplanar"`` (the other markers in view, ``markerservo.coplanar``); ``plane``
    lists the ids whose mean normal this pose took (empty when it kept its own).
    """

    detection: Detection
    size: float
    T_cam_marker: Mat
    reprojection_error_px: float
    alternative: Mat | None = None
    alternative_error_px: float = math.inf
    choice: str = "reprojection"
    plane: tuple[int, ...] = ()

    @property
    def id(self) -> int:
        return self.detection.id

    @property
    def tvec(self) -> Mat:
        return np.asarray(self.T_cam_marker[:3, 3])

    @property
    def rvec(self) -> Mat:
        return to_rvec_tvec(self.T_cam_marker)[0]

    @property
    def distance(self) -> float:
        """Euclidean distance camera -> marker centre (m)."""
        return float(np.linalg.norm(self.tvec))

    @property
    def bearing(self) -> float:
        """Seed 000 eq. (4) for a forward camera: atan2(-t_x, t_z), positive to the left (rad)."""
        t = self.tvec
        return math.atan2(-float(t[0]), float(t[2]))

    @property
    def ambiguity(self) -> float:
        """Ratio best/second reprojection error: near 1 means the flip is plausible."""
        if not math.isfinite(self.alternative_error_px) or self.alternative_error_px <= 0:
            return 0.0
        return self.reprojection_error_px / self.alternative_error_px

    def to_dict(self) -> dict[str, Any]:
        d = self.detection.to_dict()
        d.update(
            tvec=self.tvec.round(5).tolist(),
            rvec=self.rvec.round(5).tolist(),
            distance_m=round(self.distance, 5),
            bearing_deg=round(math.degrees(self.bearing), 3),
            reprojection_error_px=round(self.reprojection_error_px, 4),
            alternative_error_px=(
                round(self.alternative_error_px, 4)
                if math.isfinite(self.alternative_error_px)
                else None
            ),
            ambiguity=round(self.ambiguity, 4),
            choice=self.choice,
            plane=list(self.plane),
        )
        return d


def reprojection_error(
    camera: CameraModel, T_cam_marker: NDArray[Any], size: float, corners: NDArray[Any]
) -> float:
    """RMS distance (px) between the corners and the marker projected at T_cam_marker."""
    obj = marker_object_points(size)
    cam = (T_cam_marker[:3, :3] @ obj.T).T + T_cam_marker[:3, 3]
    proj = camera.project(cam)
    return float(np.sqrt(np.mean(np.sum((proj - corners) ** 2, axis=1))))


# Above this the IPPE solutions are not trusted and SQPnP is asked too (a good fit is < 0.5).
_IPPE_SUSPECT_PX = 2.0


def _rms(
    camera: CameraModel, obj: Mat, rvec: NDArray[Any], tvec: NDArray[Any], corners: Mat
) -> float:
    """Reprojection RMS (px) of a pose in front of the camera (the hot path of estimate_pose)."""
    if not float(np.asarray(tvec).ravel()[2]) > 0:
        return math.inf
    d = camera.project_rt(obj, rvec, tvec) - corners
    return float(np.sqrt((d * d).sum() / len(d)))


def estimate_pose(detection: Detection, camera: CameraModel, size: float) -> MarkerPose:
    """Pose of one marker with OpenCV's IPPE-square solver; both solutions kept.

    The corners are undistorted to normalised coordinates first, so pinhole and fisheye
    lenses take the same path (solvePnP itself knows no fisheye model).
    """
    corners = np.asarray(detection.corners, dtype=np.float64).reshape(4, 2)
    if not np.all(np.isfinite(corners)):
        raise GeometryError(
            f"marker {detection.id} has NaN or inf corners; cannot estimate its pose"
        )
    if not (math.isfinite(size) and size > 0):
        raise MarkerServoError(f"marker size must be positive, got {size}")
    xy = camera.undistort_points(corners)
    obj = marker_object_points(size)
    _n, rvecs, tvecs, _errs = cv2.solvePnPGeneric(
        obj, xy.reshape(4, 1, 2), np.eye(3), None, flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    sols = []
    for rv, tv in zip(rvecs, tvecs, strict=False):
        if not (np.all(np.isfinite(rv)) and np.all(np.isfinite(tv))):
            continue  # IPPE's decomposition can go NaN on an exactly fronto-parallel square
        sols.append((_rms(camera, obj, rv, tv, corners), from_rvec_tvec(rv, tv)))
    if not sols or min(e for e, _ in sols) > _IPPE_SUSPECT_PX:
        # IPPE's decomposition can go NaN on an exactly fronto-parallel square, and some
        # OpenCV 4.x builds return two wrong rotations for a small square far off-axis.
        # SQPnP (globally optimal) has neither problem; it gives one solution.
        try:
            ok, rv, tv = cv2.solvePnP(
                obj, xy.reshape(4, 1, 2), np.eye(3), None, flags=cv2.SOLVEPNP_SQPNP
            )
        except cv2.error:  # collapsed corners: SQPnP asserts on zero point variance
            ok = False
        if ok and np.all(np.isfinite(rv)) and np.all(np.isfinite(tv)) and float(tv[2, 0]) > 0:
            sols.append((_rms(camera, obj, rv, tv, corners), from_rvec_tvec(rv, tv)))
    sols = [s for s in sols if math.isfinite(s[0])]
    if not sols:
        raise GeometryError(f"no pose found for marker {detection.id} (degenerate corners)")
    sols.sort(key=lambda s: s[0])
    best_err, best = sols[0]
    alt_err, alt = sols[1] if len(sols) > 1 else (math.inf, None)
    # IPPE's closed form is off by pixels for a large, close marker (perspective strong
    # across the square); a few Levenberg-Marquardt steps on the same rays fix it.
    rv0, tv0 = to_rvec_tvec(best)
    # (3, 1) vectors: with (3,) ones OpenCV returns them unchanged.
    rv1, tv1 = cv2.solvePnPRefineLM(
        obj, xy.reshape(4, 1, 2), np.eye(3), None, rv0.reshape(3, 1), tv0.reshape(3, 1)
    )
    if np.all(np.isfinite(rv1)) and np.all(np.isfinite(tv1)):
        err = _rms(camera, obj, rv1, tv1, corners)
        if err < best_err:
            best_err, best = err, from_rvec_tvec(rv1, tv1)
    return MarkerPose(detection, size, best, best_err, alt, alt_err)


def estimate_poses(
    detections: Sequence[Detection],
    camera: CameraModel,
    sizes: MarkerSizes | float,
    coplanar: bool = True,
) -> list[MarkerPose]:
    """Poses of the markers of one frame; with ``coplanar`` the markers seen together
    choose each other's IPPE branch and share plane normals (``markerservo.coplanar``)."""
    ms = sizes if isinstance(sizes, MarkerSizes) else MarkerSizes(float(sizes))
    poses = [estimate_pose(d, camera, ms.size_for(d.id)) for d in detections]
    if not coplanar:
        return poses
    from markerservo.coplanar import resolve  # builds on this module: imported late

    return resolve(poses)
