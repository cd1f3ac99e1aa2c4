"""The video frame overlay: markers (outline, id, distance, bearing) plus a status HUD.

Seed 000 tasks 1-3 ask for "the real-time feed with the marker overlay"; the HUD adds what
the robot is doing (state, e_d eq. (5), e_theta eq. (4), the commanded v and omega).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.draw import as_bgr, draw_detections, draw_hud
from markerservo.markers import Detection
from markerservo.messages import Command
from markerservo.pose import MarkerPose

CommandLike = Command | Sequence[float]


def command_tuple(command: CommandLike | None) -> tuple[float, float, float]:
    """(v, vy, w) from a :class:`Command` or a 2-/3-sequence (v, w) / (v, vy, w)."""
    if command is None:
        return (math.nan, math.nan, math.nan)
    if isinstance(command, Command):
        return (float(command.v), float(command.vy), float(command.w))
    vals = [float(x) for x in command]
    if len(vals) == 2:
        return (vals[0], 0.0, vals[1])
    if len(vals) == 3:
        return (vals[0], vals[1], vals[2])
    raise ValueError(f"a command is (v, w) or (v, vy, w), got {len(vals)} values")


def _fmt(value: float | None, fmt: str, unit: str) -> str:
    if value is None or not math.isfinite(value):
        return "--"
    return f"{value:{fmt}}{unit}"


def hud_lines(
    state: str | None,
    command: CommandLike | None,
    telemetry: Mapping[str, float | None] | None = None,
    t: float | None = None,
) -> list[str]:
    """The HUD text: time and state, errors (degrees at the user's edge), commanded twist."""
    tel = telemetry or {}
    head = []
    if t is not None:
        head.append(f"t {t:6.2f} s")
    if state:
        head.append(str(state))
    lines = ["  ".join(head)] if head else []
    e_d = tel.get("distance_error_m")
    e_th = tel.get("heading_error_rad")
    e_th_deg = None if e_th is None or not math.isfinite(e_th) else math.degrees(e_th)
    lines.append(f"e_d {_fmt(e_d, '+.3f', ' m')}  e_th {_fmt(e_th_deg, '+.1f', ' deg')}")
    v, vy, w = command_tuple(command)
    cmd = f"v {_fmt(v, '+.3f', ' m/s')}"
    if math.isfinite(vy) and abs(vy) > 1e-9:
        cmd += f"  vy {vy:+.3f} m/s"
    cmd += f"  w {_fmt(w, '+.2f', ' rad/s')}"
    lines.append(cmd)
    return lines


def annotate(
    image: NDArray[Any],
    detections: Sequence[Detection] = (),
    poses: Sequence[MarkerPose] = (),
    camera: CameraModel | None = None,
    state: str | None = None,
    command: CommandLike | None = None,
    telemetry: Mapping[str, float | None] | None = None,
    t: float | None = None,
    highlight: int | None = None,
) -> NDArray[np.uint8]:
    """A copy of ``image`` with every marker drawn and the HUD in the top-left corner.

    The HUD sits on a translucent dark panel so it reads over a bright floor, and its text
    scales with the image width (legible at 320 px and at 1280 px).
    """
    img = draw_detections(as_bgr(image), detections, poses, camera, highlight)
    lines = hud_lines(state, command, telemetry, t)
    scale = float(np.clip(img.shape[1] / 1280.0, 0.4, 1.0))
    step = int(22 * scale / 0.5)
    width = int(max(cv2.getTextSize(s, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] for s in lines))
    x0, y0 = 4, 4
    x1 = min(img.shape[1] - 1, x0 + width + 14)
    y1 = min(img.shape[0] - 1, y0 + step * len(lines) + 6)
    roi = img[y0:y1, x0:x1]
    roi[:] = (roi * 0.45).astype(np.uint8)  # darken in place: a translucent panel
    return draw_hud(img, lines, origin=(x0 + 6, y0 + step - 4), scale=scale)
