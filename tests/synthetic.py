"""A tiny marker renderer for tests: known pose in, image and true corners out.

Pinhole camera, no distortion. The marker bitmap (black border + white quiet zone) is
mapped into the image by the plane homography H = K [r1 r2 t] A (A: bitmap pixel ->
marker-plane metres), rendered at ``supersample`` times the resolution and box-filtered
down (cv2.INTER_AREA) so edges are anti-aliased like a real camera's.

Pixel-centre convention (OpenCV): pixel (row i, col j) has its centre at (x=j, y=i), so
the outer corner of a bitmap is at (-0.5, -0.5) in its own pixel coordinates.

This is deliberately independent of ``markerservo.sim`` (a test must not use the code
under test to make its own ground truth).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.markers import marker_bits, marker_image
from markerservo.pose import marker_object_points, rot_x, rot_y, rot_z, se3

WIDTH, HEIGHT, FOCAL = 640, 480, 500.0


def test_camera(width: int = WIDTH, height: int = HEIGHT, f: float = FOCAL) -> CameraModel:
    """f = 500 px, principal point at the image centre ((W-1)/2, (H-1)/2)."""
    K = np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
    return CameraModel(K, np.zeros(5), width, height, name="synthetic")


test_camera.__test__ = False  # type: ignore[attr-defined]  # not a pytest test


@dataclass(frozen=True)
class Placed:
    """One marker in the scene: dictionary, id, edge length (m) and T_cam_marker."""

    dictionary: str
    id: int
    size: float
    T_cam_marker: NDArray[np.float64]


def pose_facing(
    x: float, y: float, z: float, roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0
) -> NDArray[np.float64]:
    """T_cam_marker of a marker at optical (x, y, z) facing the camera, then tilted.

    Facing: marker z points back at the camera (optical -z), marker y up (optical -y).
    ``pitch`` tilts about the marker x axis, ``yaw`` about its y axis, ``roll`` about z.
    """
    R_face = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    return se3(R_face @ rot_x(pitch) @ rot_y(yaw) @ rot_z(roll), [x, y, z])


def true_corners(camera: CameraModel, m: Placed) -> NDArray[np.float64]:
    """Projected black-square corners, TL TR BR BL."""
    obj = marker_object_points(m.size)
    cam = (m.T_cam_marker[:3, :3] @ obj.T).T + m.T_cam_marker[:3, 3]
    return camera.project(cam)


def _bitmap(dictionary: str, marker_id: int, ppb: int, quiet: int) -> NDArray[np.uint8]:
    img = marker_image(dictionary, marker_id, pixels_per_bit=ppb)
    return np.pad(img, quiet * ppb, constant_values=255)


def render(
    markers: Sequence[Placed],
    camera: CameraModel | None = None,
    background: int = 128,
    noise_sigma: float = 0.0,
    seed: int = 0,
    supersample: int = 4,
    ppb: int = 16,
    quiet_bits: int = 1,
) -> NDArray[np.uint8]:
    """Gray uint8 image of the markers (later ones drawn over earlier ones)."""
    cam = camera or test_camera()
    w, h = cam.size
    s = supersample
    # Fine-grid pixel centres: u_fine = s*(u + 0.5) - 0.5.
    S = np.array([[s, 0.0, (s - 1) / 2.0], [0.0, s, (s - 1) / 2.0], [0.0, 0.0, 1.0]])
    K_fine = S @ cam.K
    img = np.full((h * s, w * s), float(background), dtype=np.float32)
    for m in markers:
        bmp = _bitmap(m.dictionary, m.id, ppb, quiet_bits)
        n = bmp.shape[0]
        modules = marker_bits(m.dictionary) + 2  # bits + black border, what ``size`` spans
        metres_per_px = m.size / (modules * ppb)
        # bitmap pixel (x, y) -> marker plane (X right, Y up), centre of the bitmap at 0.
        A = np.array(
            [
                [metres_per_px, 0.0, (0.5 - n / 2.0) * metres_per_px],
                [0.0, -metres_per_px, (n / 2.0 - 0.5) * metres_per_px],
                [0.0, 0.0, 1.0],
            ]
        )
        T = m.T_cam_marker
        H = K_fine @ np.column_stack([T[:3, 0], T[:3, 1], T[:3, 3]]) @ A
        # Warp only the bitmap's bounding box (much faster than the whole fine image).
        edge = np.array(
            [[-0.5, -0.5, 1], [n - 0.5, -0.5, 1], [n - 0.5, n - 0.5, 1], [-0.5, n - 0.5, 1]]
        )
        q = (H @ edge.T).T
        if np.any(q[:, 2] <= 0):
            continue  # (partly) behind the camera: not drawn
        q = q[:, :2] / q[:, 2:]
        x0, y0 = np.maximum(np.floor(q.min(axis=0)).astype(int) - 2, 0)
        x1, y1 = np.minimum(np.ceil(q.max(axis=0)).astype(int) + 2, [w * s, h * s])
        if x1 <= x0 or y1 <= y0:
            continue
        Hr = np.array([[1.0, 0, -x0], [0, 1.0, -y0], [0, 0, 1.0]]) @ H
        roi = (int(x1 - x0), int(y1 - y0))
        warped = cv2.warpPerspective(
            bmp.astype(np.float32), Hr, roi, flags=cv2.INTER_LINEAR, borderValue=0.0
        )
        mask = cv2.warpPerspective(
            np.ones_like(bmp, dtype=np.float32), Hr, roi, flags=cv2.INTER_LINEAR, borderValue=0.0
        )
        img[y0:y1, x0:x1] = img[y0:y1, x0:x1] * (1.0 - mask) + warped
    small = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
    if noise_sigma > 0:
        small = small + np.random.default_rng(seed).normal(0.0, noise_sigma, small.shape)
    return np.clip(np.rint(small), 0, 255).astype(np.uint8)


def render_one(
    dictionary: str,
    marker_id: int,
    size: float,
    T_cam_marker: NDArray[np.float64],
    noise_sigma: float = 0.0,
    seed: int = 0,
) -> tuple[NDArray[np.uint8], NDArray[np.float64]]:
    """Image of one marker and its true corners (TL TR BR BL, px)."""
    m = Placed(dictionary, marker_id, size, T_cam_marker)
    cam = test_camera()
    return render([m], cam, noise_sigma=noise_sigma, seed=seed), true_corners(cam, m)
