"""Overlays: marker outline, id, axes, distance/bearing (seed 000 task 1), and HUD text."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.markers import Detection, to_8bit
from markerservo.pose import MarkerPose

GREEN = (0, 200, 0)
RED = (0, 0, 255)
BLUE = (255, 80, 0)
YELLOW = (0, 220, 255)
WHITE = (255, 255, 255)
BLACK = (0, 0, 0)


def as_bgr(image: NDArray[Any]) -> NDArray[np.uint8]:
    """A writable 3-channel uint8 copy to draw on."""
    img = np.asarray(image)
    if img.dtype == np.uint16:
        img = to_8bit(img)
    if img.ndim == 2 or img.shape[2] == 1:
        return np.asarray(cv2.cvtColor(img.reshape(img.shape[:2]), cv2.COLOR_GRAY2BGR))
    if img.shape[2] == 4:
        return np.asarray(cv2.cvtColor(img, cv2.COLOR_BGRA2BGR))
    return img.copy()


def put_text(
    img: NDArray[np.uint8],
    text: str,
    org: tuple[int, int],
    scale: float = 0.5,
    color: tuple[int, int, int] = WHITE,
) -> None:
    """Text with a dark outline so it reads on any background.

    The outline is the text's own (anti-aliased) mask grown by one pixel, not a second,
    thicker stroke: from OpenCV 5 a thicker stroke also widens every glyph's advance, so
    the outline drifted away from the letters along the line.
    """
    if img.ndim != 3 or img.shape[2] != 3:
        cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, color, 1, cv2.LINE_AA)
        return
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x, y = int(org[0]), int(org[1])
    pad = 3
    x0, y0 = max(0, x - pad), max(0, y - h - pad)
    x1, y1 = min(img.shape[1], x + w + pad), min(img.shape[0], y + base + pad)
    if x1 <= x0 or y1 <= y0:
        return
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.putText(mask, text, (x - x0, y - y0), cv2.FONT_HERSHEY_SIMPLEX, scale, 255, 1, cv2.LINE_AA)
    outline = cv2.dilate(mask, np.ones((3, 3), np.uint8))
    roi = img[y0:y1, x0:x1].astype(np.float32)
    a_out = outline[..., None].astype(np.float32) / 255.0
    a_txt = mask[..., None].astype(np.float32) / 255.0
    roi *= 1.0 - a_out
    roi = roi * (1.0 - a_txt) + np.asarray(color, np.float32) * a_txt
    img[y0:y1, x0:x1] = np.clip(roi + 0.5, 0, 255).astype(np.uint8)


def draw_axes(
    img: NDArray[np.uint8], camera: CameraModel, T_cam_marker: NDArray[Any], length: float
) -> None:
    """Marker frame axes: x red, y green, z blue (drawn only when in front of the camera)."""
    pts = np.array([[0, 0, 0], [length, 0, 0], [0, length, 0], [0, 0, length]], dtype=np.float64)
    cam = (T_cam_marker[:3, :3] @ pts.T).T + T_cam_marker[:3, 3]
    pix = camera.project(cam)
    if not np.all(np.isfinite(pix)):
        return
    o = tuple(int(np.rint(v)) for v in pix[0])
    for k, color in ((1, RED), (2, GREEN), (3, BLUE)):
        p = tuple(int(np.rint(v)) for v in pix[k])
        cv2.line(img, o, p, color, 2, cv2.LINE_AA)


def draw_detections(
    image: NDArray[Any],
    detections: Sequence[Detection],
    poses: Sequence[MarkerPose] = (),
    camera: CameraModel | None = None,
    highlight: int | None = None,
) -> NDArray[np.uint8]:
    """Outline, id and (with poses and a camera) axes, distance and bearing of each marker."""
    img = as_bgr(image)
    by_id = {(p.detection.dictionary, p.id): p for p in poses}
    for d in detections:
        color = YELLOW if d.id == highlight else GREEN
        pts = np.round(d.corners).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], True, color, 2, cv2.LINE_AA)
        tl = tuple(int(v) for v in np.round(d.corners[0]))
        cv2.circle(img, tl, 4, RED, -1)
        c = d.center
        label = f"id {d.id}"
        pose = by_id.get((d.dictionary, d.id))
        if pose is not None:
            label += f"  {pose.distance:.2f} m  {math.degrees(pose.bearing):+.1f} deg"
            if camera is not None:
                draw_axes(img, camera, pose.T_cam_marker, pose.size * 0.5)
        top = int(d.corners[:, 1].min()) - 8
        put_text(img, label, (int(c[0]) - 40, max(14, top)), 0.5, color)
    return img


def draw_hud(
    img: NDArray[np.uint8],
    lines: Sequence[str],
    origin: tuple[int, int] = (8, 20),
    scale: float = 0.5,
) -> NDArray[np.uint8]:
    """Status lines in the top-left corner (state, errors, commanded v/w)."""
    x, y = origin
    step = int(22 * scale / 0.5)
    for i, line in enumerate(lines):
        put_text(img, line, (x, y + i * step), scale)
    return img
