"""Overlays: marker outline, id, axes, distance/bearing (seed 000 task 1), and HUD text."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import lru_cache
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


_OUTLINE_KERNEL = np.ones((3, 3), np.uint8)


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
    put_lines(img, [(text, org)], scale, color)


def put_lines(
    img: NDArray[np.uint8],
    lines: Sequence[tuple[str, tuple[int, int]]],
    scale: float = 0.5,
    color: tuple[int, int, int] = WHITE,
) -> None:
    """``put_text`` of several (text, origin) lines at once: one mask and one blend for
    the box around them all (the run video's HUD, drawn for every frame, on its thread).
    The same pixels as one ``put_text`` a line where their boxes do not overlap."""
    if not lines:
        return
    if img.ndim != 3 or img.shape[2] != 3:
        for text, org in lines:
            cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, color, 1, cv2.LINE_AA)
        return
    pad = 3
    boxes = []
    for text, org in lines:
        (w, h), base = text_size(text, scale)
        x, y = int(org[0]), int(org[1])
        boxes.append((text, x, y, x - pad, y - h - pad, x + w + pad, y + base + pad))
    x0, y0 = max(0, min(b[3] for b in boxes)), max(0, min(b[4] for b in boxes))
    x1 = min(img.shape[1], max(b[5] for b in boxes))
    y1 = min(img.shape[0], max(b[6] for b in boxes))
    if x1 <= x0 or y1 <= y0:
        return
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    for text, x, y, *_ in boxes:
        cv2.putText(mask, text, (x - x0, y - y0), cv2.FONT_HERSHEY_SIMPLEX, scale, 255, 1,
                    cv2.LINE_AA)  # fmt: skip
    outline = cv2.dilate(mask, _OUTLINE_KERNEL)
    roi = img[y0:y1, x0:x1]
    # roi (1 - outline) + colour x text, in two OpenCV blends (NumPy float blending cost
    # 4x as much on the video thread, where every frame's HUD is drawn)
    inv = cv2.bitwise_not(outline)
    w_txt = cv2.multiply(mask, 1.0 / 255.0, dtype=cv2.CV_32F)
    dark = cv2.multiply(roi, cv2.merge((inv, inv, inv)), scale=1.0 / 255.0)
    ink = np.empty_like(roi)
    ink[:] = color
    roi[:] = cv2.blendLinear(ink, dark, w_txt, 1.0 - w_txt)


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


Rect = tuple[int, int, int, int]  # x0, y0, x1, y1 in pixels, x1 and y1 exclusive
FONT = cv2.FONT_HERSHEY_SIMPLEX
LABEL_PAD = 3  # px of background around a label's text


@lru_cache(maxsize=256)
def text_size(text: str, scale: float) -> tuple[tuple[int, int], int]:
    """``cv2.getTextSize`` (~20 us a call), kept: a video's legend and labels recur."""
    (w, h), base = cv2.getTextSize(text, FONT, scale, 1)
    return (int(w), int(h)), int(base)


def label_size(text: str, scale: float = 0.5) -> tuple[int, int]:
    """Width and height (px) of a label's box: its text plus the padding."""
    (w, h), base = text_size(text, scale)
    return w + 2 * LABEL_PAD, h + base + 2 * LABEL_PAD


def _area(a: Rect, b: Rect) -> int:
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    return w * h if w > 0 and h > 0 else 0


def _clamp(x: int, y: int, w: int, h: int, frame: tuple[int, int]) -> Rect:
    x = max(0, min(x, frame[0] - w))
    y = max(0, min(y, frame[1] - h))
    return (x, y, x + w, y + h)


def place_labels(
    targets: Sequence[Rect],
    sizes: Sequence[tuple[int, int]],
    frame: tuple[int, int],
    avoid: Sequence[Rect] = (),
) -> list[Rect]:
    """Where to put one label per target box (a marker's bounding box), inside the
    ``frame`` (width, height): greedy, in the given order (put the most important first).

    Each label takes the first of these spots that overlaps no label placed before it, no
    target and nothing in ``avoid`` (a HUD panel): above its target, below, right, left,
    then stacked further above and below; all shifted into the frame. When none is free it
    takes the one that overlaps least, labels counting most. A solver would find more free
    layouts; with the few markers a camera sees at once greedy is enough, and predictable.
    """
    placed: list[Rect] = []
    fixed = [*targets, *avoid]
    for (bx0, by0, bx1, by1), (w, h) in zip(targets, sizes, strict=True):
        cx, cy, g = (bx0 + bx1) // 2, (by0 + by1) // 2, 4
        spots = [
            (cx - w // 2, by0 - g - h),
            (cx - w // 2, by1 + g),
            (bx1 + g, cy - h // 2),
            (bx0 - g - w, cy - h // 2),
        ]
        for k in range(1, 5):
            spots += [
                (cx - w // 2, by0 - g - h - k * (h + 2)),
                (cx - w // 2, by1 + g + k * (h + 2)),
            ]
        best: tuple[int, Rect] | None = None
        for x, y in spots:
            r = _clamp(x, y, w, h, frame)
            cost = 10 * sum(_area(r, o) for o in placed) + sum(_area(r, o) for o in fixed)
            if best is None or cost < best[0]:
                best = (cost, r)
            if cost == 0:
                break
        assert best is not None
        placed.append(best[1])
    return placed


def draw_label(
    img: NDArray[np.uint8],
    text: str,
    rect: Rect,
    color: tuple[int, int, int] = WHITE,
    scale: float = 0.5,
) -> None:
    """``text`` on a dark translucent box filling ``rect`` (from :func:`place_labels`)."""
    x0, y0, x1, y1 = (max(0, rect[0]), max(0, rect[1]),
                      min(img.shape[1], rect[2]), min(img.shape[0], rect[3]))  # fmt: skip
    if x1 <= x0 or y1 <= y0:
        return
    roi = img[y0:y1, x0:x1]
    roi[:] = (roi * 0.3).astype(np.uint8)
    (_, h), _ = text_size(text, scale)
    org = (rect[0] + LABEL_PAD, rect[1] + LABEL_PAD + h)
    cv2.putText(img, text, org, FONT, scale, color, 1, cv2.LINE_AA)


def marker_box(d: Detection) -> Rect:
    """The pixel bounding box of a detection's corners."""
    c = np.asarray(d.corners, dtype=np.float64)
    x0, y0 = np.floor(c.min(axis=0)).astype(int)
    x1, y1 = np.ceil(c.max(axis=0)).astype(int)
    return (int(x0), int(y0), int(x1) + 1, int(y1) + 1)


def default_label(d: Detection, pose: MarkerPose | None) -> str:
    """``id 7`` and, with a pose, the distance from the camera and the bearing."""
    if pose is None:
        return f"id {d.id}"
    return f"id {d.id}  {pose.distance:.2f} m  {math.degrees(pose.bearing):+.1f} deg"


def draw_detections(
    image: NDArray[Any],
    detections: Sequence[Detection],
    poses: Sequence[MarkerPose] = (),
    camera: CameraModel | None = None,
    highlight: int | None = None,
    labels: Mapping[tuple[str, int], str] | None = None,
    avoid: Sequence[Rect] = (),
    scale: float = 0.5,
) -> NDArray[np.uint8]:
    """Outline, id and (with poses and a camera) axes, distance and bearing of each marker.

    ``labels`` replaces the text by (dictionary, id); labels sit on a dark box inside the
    image and do not overlap each other nor ``avoid`` (:func:`place_labels`), the
    highlighted marker's first.
    """
    return draw_detections_on(as_bgr(image), detections, poses, camera, highlight, labels,
                               avoid, scale)  # fmt: skip


def draw_detections_on(
    img: NDArray[np.uint8],
    detections: Sequence[Detection],
    poses: Sequence[MarkerPose],
    camera: CameraModel | None,
    highlight: int | None,
    labels: Mapping[tuple[str, int], str] | None,
    avoid: Sequence[Rect],
    scale: float,
) -> NDArray[np.uint8]:
    """``draw_detections`` on ``img`` itself (a copy the caller made)."""
    by_id = {(p.detection.dictionary, p.id): p for p in poses}
    order = sorted(detections, key=lambda d: (d.id != highlight, float(d.center[0])))
    for d in order:
        color = YELLOW if d.id == highlight else GREEN
        pts = np.round(d.corners).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], True, color, 2, cv2.LINE_AA)
        tl = tuple(int(v) for v in np.round(d.corners[0]))
        cv2.circle(img, tl, 4, RED, -1)
        pose = by_id.get((d.dictionary, d.id))
        if pose is not None and camera is not None:
            draw_axes(img, camera, pose.T_cam_marker, pose.size * 0.5)
    texts = [
        (labels or {}).get((d.dictionary, d.id)) or default_label(d, by_id.get((d.dictionary, d.id)))
        for d in order
    ]  # fmt: skip
    rects = place_labels(
        [marker_box(d) for d in order], [label_size(t, scale) for t in texts],
        (img.shape[1], img.shape[0]), avoid,
    )  # fmt: skip
    for d, text, rect in zip(order, texts, rects, strict=True):
        draw_label(img, text, rect, YELLOW if d.id == highlight else GREEN, scale)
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
    put_lines(img, [(line, (x, y + i * step)) for i, line in enumerate(lines)], scale)
    return img
