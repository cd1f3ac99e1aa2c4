"""The video frame overlay: markers (outline, id, distance, bearing) plus a status HUD.

Seed 000 tasks 1-3 ask for "the real-time feed with the marker overlay"; the HUD adds what
the robot is doing (state, x_R eq. (2), e_d eq. (5), e_theta eq. (4), the commanded v and
omega). With an onboard camera every number is in base_link, the frame e_d is computed
in: a marker's label says its x_R (how far ahead of the robot's base it is), not its
distance from the camera, and a legend at the bottom says so.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.draw import (
    Rect,
    as_bgr,
    draw_detections_on,
    draw_hud,
    draw_label,
    label_size,
    text_size,
)
from markerservo.markers import Detection
from markerservo.messages import Command, MarkerObservation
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
    x_R: float | None = None,
) -> list[str]:
    """The HUD text: time and state, the target's x_R (when given), errors (degrees at the
    user's edge), commanded twist."""
    tel = telemetry or {}
    head = []
    if t is not None:
        head.append(f"t {t:6.2f} s")
    if state:
        head.append(str(state))
    lines = ["  ".join(head)] if head else []
    if x_R is not None:
        lines.append(f"x_R {_fmt(x_R, '.3f', ' m')} (target, base_link)")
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


def legend_line(onboard: bool, d_desired: float | None = None) -> str:
    """What the numbers on the frame mean (the bottom line of the overlay)."""
    if not onboard:
        return "marker labels: distance from the camera, bearing"
    if d_desired is not None:
        return f"x_R: marker ahead of base_link | e_d = x_R - d_desired ({d_desired:g} m)"
    return "x_R: marker ahead of base_link, deg: its bearing atan2(y_R, x_R)"


def base_link_labels(markers: Sequence[MarkerObservation]) -> dict[tuple[str, int], str]:
    """Marker labels in base_link: seed 000's x_R and bearing e_theta = atan2(y_R, x_R)."""
    return {
        (m.dictionary, m.id): f"id {m.id}  x_R {m.x_R:.2f} m  {math.degrees(m.bearing):+.1f} deg"
        for m in markers
    }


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
    markers: Sequence[MarkerObservation] | None = None,
    d_desired: float | None = None,
) -> NDArray[np.uint8]:
    """A copy of ``image`` with every marker drawn and the HUD in the top-left corner.

    ``markers`` (an onboard camera's, in base_link) label the markers with x_R and their
    bearing, and put the highlighted one's x_R in the HUD; without them a label gives the
    distance from the camera. ``d_desired`` (chase's) goes into the legend: e_d = x_R -
    d_desired. The HUD and the legend sit on translucent dark panels so they read over a
    bright floor; marker labels are placed inside the frame, clear of each other and of
    the panels. Text scales with the image width (legible at 320 px and at 1280 px).
    """
    img = as_bgr(image)
    onboard = markers is not None
    target = next((m for m in markers or () if m.id == highlight), None)
    lines = hud_lines(state, command, telemetry, t, None if target is None else target.x_R)
    scale = float(np.clip(img.shape[1] / 1280.0, 0.4, 1.0))
    step = int(22 * scale / 0.5)
    width = max(text_size(s, scale)[0][0] for s in lines)
    x0, y0 = 4, 4
    x1 = min(img.shape[1] - 1, x0 + width + 14)
    y1 = min(img.shape[0] - 1, y0 + step * len(lines) + 6)
    legend = legend_line(onboard, d_desired)
    lw, lh = label_size(legend, scale * 0.9)
    legend_rect: Rect = (4, img.shape[0] - 4 - lh, 4 + lw, img.shape[0] - 4)
    img = draw_detections_on(
        img, detections, poses, camera, highlight,
        base_link_labels(markers) if markers else None, [(x0, y0, x1, y1), legend_rect], scale,
    )  # fmt: skip
    roi = img[y0:y1, x0:x1]
    roi[:] = (roi * 0.45).astype(np.uint8)  # darken in place: a translucent panel
    draw_label(img, legend, legend_rect, (220, 220, 220), scale * 0.9)
    return draw_hud(img, lines, origin=(x0 + 6, y0 + step - 4), scale=scale)
