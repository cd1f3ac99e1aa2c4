"""The overlay on a run's frames: marker outlines and the HUD panel, the HUD's text."""

from __future__ import annotations

import math

import cv2
import numpy as np

from markerservo.camera import CameraModel
from markerservo.markers import Detector, marker_image
from markerservo.messages import Command
from markerservo.pose import estimate_poses
from markerservo.report import annotate
from markerservo.report.overlay import hud_lines


def test_annotate_draws_marker_and_hud() -> None:
    cam = CameraModel.from_fov(640, 480, 60.0)
    img = np.full((480, 640, 3), 255, np.uint8)
    tag = marker_image("DICT_5X5_250", 7, pixels_per_bit=20)
    tag = cv2.cvtColor(tag, cv2.COLOR_GRAY2BGR)
    img[200 : 200 + tag.shape[0], 300 : 300 + tag.shape[1]] = tag
    dets = Detector("DICT_5X5_250").detect(img)
    assert [d.id for d in dets] == [7]
    poses = estimate_poses(dets, cam, 0.1)
    out = annotate(
        img,
        dets,
        poses,
        cam,
        "CHASE",
        Command(0.1, 0.0, -0.2),
        {"distance_error_m": 0.3, "heading_error_rad": 0.1},
        t=1.0,
    )
    assert out.shape == img.shape and out is not img
    assert not np.array_equal(img, out)
    corner = np.round(dets[0].corners[1]).astype(int)  # TR corner: on the green outline
    patch = out[corner[1] - 1 : corner[1] + 2, corner[0] - 1 : corner[0] + 2].reshape(-1, 3)
    assert np.any((patch[:, 1] > 150) & (patch[:, 2] < 100)), "no green outline at the corner"
    assert out[10:40, 10:60].mean() < 160, "HUD panel not darkened"


def test_hud_lines_text() -> None:
    lines = hud_lines(
        "CHASE",
        (0.1, 0.0, -0.25),
        {"distance_error_m": 0.123, "heading_error_rad": math.radians(-4.5)},
        t=2.0,
    )
    assert lines[0] == "t   2.00 s  CHASE"
    assert "+0.123 m" in lines[1] and "-4.5 deg" in lines[1]
    assert "vy" not in lines[2] and "-0.25 rad/s" in lines[2]
    lines = hud_lines("ALIGN", Command(0.0, 0.05, 0.0), {"distance_error_m": math.nan})
    assert "vy +0.050" in lines[-1]
    assert "e_d --" in lines[-2] and "e_th --" in lines[-2]
