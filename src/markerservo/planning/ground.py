"""Pixel <-> floor-plane mapping through the camera model (seed 002, "image plane to world").

Seed 002 turns way-point pixels into camera-frame poses by pasting marker-sized patches
into the image and running ``estimatePoseSingleMarkers`` on them. Here a pixel is mapped
exactly instead: its ray ``d = (x, y, 1)`` (``CameraModel.undistort_points``, so pinhole
and fisheye alike) meets the floor plane ``n . p = n . o`` at ``p = s d`` with
``s = (n . o) / (n . d)``; the floor frame coordinates are ``R^T (p - o)``.

The floor frame ``F`` (REP-103): origin on the floor, x and y in the floor, z up towards
the camera. ``T_cam_floor`` is the pose of F in the camera's optical frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.errors import GeometryError, MarkerServoError, PlanFailure, PlanningError
from markerservo.pose import MarkerPose, inv, se3

FloatArray = NDArray[np.float64]


def _as_transform(T: NDArray[Any], name: str) -> FloatArray:
    M = np.asarray(T, dtype=np.float64)
    if M.shape != (4, 4) or not np.all(np.isfinite(M)):
        raise GeometryError(f"{name} must be a finite 4x4 transform, got shape {M.shape}")
    R = M[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise GeometryError(f"{name} has no proper rotation in its upper-left 3x3 block")
    return M


@dataclass(frozen=True, eq=False)
class GroundPlane:
    """The floor as seen from the camera: ``T_cam_floor`` (floor frame in the optical frame)."""

    T_cam_floor: FloatArray

    def __post_init__(self) -> None:
        T = _as_transform(self.T_cam_floor, "T_cam_floor")
        n = T[:3, 2]
        # The camera must be above the floor (on the side the floor's z axis points to).
        if float(n @ T[:3, 3]) >= 0:
            raise GeometryError(
                "the camera is not above the floor plane (floor z axis must point towards "
                "the camera); check the extrinsics or the floor markers"
            )
        object.__setattr__(self, "T_cam_floor", T)

    # --- construction -------------------------------------------------------------
    @classmethod
    def from_T_world_cam(cls, T_world_cam: NDArray[Any]) -> GroundPlane:
        """The floor is the world's z = 0 plane (world z up)."""
        return cls(inv(_as_transform(T_world_cam, "T_world_cam")))

    @classmethod
    def from_markers(cls, marker_poses: Sequence[MarkerPose]) -> GroundPlane:
        """Fit the floor from markers lying flat on it (their z axes point up).

        One marker: its pose is the floor frame. Several: the normal is the mean of the
        markers' z axes, the height the mean offset of their centres; origin and x axis
        come from the first marker (projected into the plane), so the frame is stable.
        """
        if not marker_poses:
            raise PlanningError(
                "no floor marker visible to estimate the ground plane; give the camera "
                "extrinsics or put a marker flat on the floor",
                PlanFailure.NO_FLOOR,
            )
        Ts = [np.asarray(p.T_cam_marker, dtype=np.float64) for p in marker_poses]
        if len(Ts) == 1:
            return cls(Ts[0].copy())
        n = np.sum([T[:3, 2] for T in Ts], axis=0)
        n /= np.linalg.norm(n)
        d = float(np.mean([n @ T[:3, 3] for T in Ts]))  # plane n . p = d
        first = Ts[0]
        origin = first[:3, 3] - (n @ first[:3, 3] - d) * n
        x = first[:3, 0] - (first[:3, 0] @ n) * n
        x /= np.linalg.norm(x)
        y = np.cross(n, x)
        return cls(se3(np.column_stack([x, y, n]), origin))

    def refine(
        self,
        corners: Sequence[NDArray[Any]],
        sizes: Sequence[float],
        heights: Sequence[float],
        camera: CameraModel,
    ) -> GroundPlane:
        """Refine the floor's tilt and distance from several flat markers at once.

        One small marker constrains the floor's tilt poorly (the weak direction of every
        PnP); markers spread over the image, each flat at a known height above the floor
        (the target at 0, the robot's on its top plate), constrain it far better together.
        Least squares over the corner reprojection error (pixels): the floor tilt (2), its
        distance (1) and each marker's in-plane pose (x, y, yaw). The refined floor frame is
        anchored on the first marker (origin below its centre, x along its x axis), as
        ``from_markers`` anchors it.
        """
        from scipy.optimize import least_squares

        from markerservo.pose import marker_object_points, rot_x, rot_y, rot_z

        cs = [np.asarray(c, dtype=np.float64).reshape(4, 2) for c in corners]
        if len(cs) != len(sizes) or len(cs) != len(heights):
            raise MarkerServoError("refine needs one size and one height per marker")
        if len(cs) < 2:
            return self
        init = []
        for c, h in zip(cs, heights, strict=True):
            g = self.pixel_to_ground(c, camera, h)
            if not np.all(np.isfinite(g)):
                return self
            x_axis = (g[1] - g[0]) + (g[2] - g[3])
            ctr = g.mean(axis=0)
            init += [ctr[0], ctr[1], math.atan2(x_axis[1], x_axis[0])]
        obj = [marker_object_points(s) for s in sizes]
        T0 = self.T_cam_floor

        def floor_of(p: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.asarray(T0 @ se3(rot_x(p[0]) @ rot_y(p[1]), [0.0, 0.0, p[2]]))

        def residuals(p: NDArray[np.float64]) -> NDArray[np.float64]:
            T = floor_of(p)
            out = []
            for i, (c, o, h) in enumerate(zip(cs, obj, heights, strict=True)):
                x, y, yaw = p[3 + 3 * i : 6 + 3 * i]
                pts = o @ rot_z(yaw).T + [x, y, h]
                proj = camera.project(pts @ T[:3, :3].T + T[:3, 3])
                out.append((proj - c).ravel())
            r = np.concatenate(out)
            return np.where(np.isfinite(r), r, 1e3)

        sol = least_squares(residuals, np.array([0.0, 0.0, 0.0, *init]), method="lm")
        if not sol.success:
            return self
        T = floor_of(sol.x)
        # Re-anchor on the first marker's fitted pose: origin below its centre, x along it.
        x0, y0, yaw0 = sol.x[3:6]
        return GroundPlane(T @ se3(rot_z(yaw0), [x0, y0, 0.0]))

    # --- accessors ----------------------------------------------------------------
    @property
    def normal_cam(self) -> FloatArray:
        """Unit floor normal (up) in the optical frame."""
        return np.asarray(self.T_cam_floor[:3, 2])

    @property
    def camera_height(self) -> float:
        """Distance from the camera centre to the floor (m)."""
        return float(-(self.normal_cam @ self.T_cam_floor[:3, 3]))

    @property
    def T_floor_cam(self) -> FloatArray:
        return inv(self.T_cam_floor)

    # --- mapping ------------------------------------------------------------------
    def rays_to_ground(self, xy_normalized: NDArray[Any], height: float = 0.0) -> FloatArray:
        """Normalised image coordinates -> Nx2 floor (x, y) on the plane ``z = height``.

        Rays parallel to the plane or pointing away from it give NaN.
        """
        xy = np.asarray(xy_normalized, dtype=np.float64).reshape(-1, 2)
        d = np.column_stack([xy, np.ones(xy.shape[0])])
        R, o = self.T_cam_floor[:3, :3], self.T_cam_floor[:3, 3]
        n = R[:, 2]
        num = float(n @ o) + height  # n . p = n . o + height on the raised plane
        den = d @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            s = num / den
        s = np.where((np.abs(den) > 1e-12) & (s > 0), s, np.nan)
        p = d * s[:, None]
        local = (p - o) @ R  # R^T (p - o) row-wise
        return np.asarray(local[:, :2])

    def pixel_to_ground(
        self, pixels: NDArray[Any], camera: CameraModel, height: float = 0.0
    ) -> FloatArray:
        """Nx2 pixels -> Nx2 floor (x, y) in metres where their rays meet ``z = height``.

        Pixels whose undistortion does not reproject onto themselves (a fish-eye's rays at
        or beyond 90 degrees, which normalised coordinates cannot hold) give NaN.
        """
        px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        xy = camera.undistort_points(px)
        if np.any(camera.dist):
            bad = np.linalg.norm(camera.distort_normalized(xy) - px, axis=1) > 0.5
            xy[bad] = np.nan
        return self.rays_to_ground(xy, height)

    def ground_to_cam(self, xy: NDArray[Any], height: float = 0.0) -> FloatArray:
        """Nx2 floor points (at ``z = height``) -> Nx3 points in the optical frame."""
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        P = np.column_stack([pts, np.full(pts.shape[0], float(height))])
        return np.asarray(P @ self.T_cam_floor[:3, :3].T + self.T_cam_floor[:3, 3])

    def ground_to_pixel(
        self, xy: NDArray[Any], camera: CameraModel, height: float = 0.0
    ) -> FloatArray:
        """Nx2 floor points -> Nx2 pixels (lens distortion applied; NaN behind the camera)."""
        return camera.project(self.ground_to_cam(xy, height))

    def metres_per_pixel(self, pixel: Sequence[float], camera: CameraModel) -> float:
        """Floor size of one pixel near ``pixel``: sqrt of the area of the pixel's footprint."""
        u, v = float(pixel[0]), float(pixel[1])
        g = self.pixel_to_ground(np.array([[u, v], [u + 1.0, v], [u, v + 1.0]]), camera)
        a, b = g[1] - g[0], g[2] - g[0]
        area = abs(float(a[0] * b[1] - a[1] * b[0]))
        if not math.isfinite(area) or area <= 0:
            raise GeometryError(f"pixel ({u:.1f}, {v:.1f}) does not see the floor")
        return math.sqrt(area)

    def to_floor_point(self, p_cam: NDArray[Any]) -> FloatArray:
        """A 3-D optical-frame point in floor coordinates (x, y, z above the floor)."""
        p = np.asarray(p_cam, dtype=np.float64).reshape(3)
        return np.asarray(self.T_cam_floor[:3, :3].T @ (p - self.T_cam_floor[:3, 3]))
