"""Pose accuracy on images rendered from known poses (0.10 m marker, 640x480, f = 500 px).

Run as a script to print the table quoted in the issue note:
    .venv/bin/python tests/test_pose_accuracy.py
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # repo root, for `python tests/...`
from markerservo.markers import Detector
from markerservo.pose import angle_between, estimate_pose
from tests.synthetic import pose_facing, render_one, test_camera

SIZE = 0.10
NOISE_SIGMA = 3.0  # gray levels (of 255), Gaussian, per pixel
N_POSES = 20


def accuracy(
    z: float, noise_sigma: float, n: int = N_POSES, seed: int = 0, refine_edges: bool = False
) -> dict[str, float]:
    """Median position error (m) and angle error (rad) over ``n`` random poses at depth z.

    Poses: centre anywhere in the middle 70 % of the image, any roll, tilt up to 35 deg
    about each in-plane axis.
    """
    rng = np.random.default_rng(seed)
    cam = test_camera()
    det = Detector(refine_edges=refine_edges)
    pos, ang, found = [], [], 0
    for i in range(n):
        x = rng.uniform(-0.35, 0.35) * z * cam.width / (2 * cam.fx)  # type: ignore[operator]
        y = rng.uniform(-0.35, 0.35) * z * cam.height / (2 * cam.fy)  # type: ignore[operator]
        T = pose_facing(
            x,
            y,
            z,
            roll=rng.uniform(-math.pi, math.pi),
            pitch=rng.uniform(-0.6, 0.6),
            yaw=rng.uniform(-0.6, 0.6),
        )
        img, _ = render_one("DICT_5X5_250", 7, SIZE, T, noise_sigma=noise_sigma, seed=seed + i)
        dets = det.detect(img, "gray")
        if not dets:
            continue
        found += 1
        p = estimate_pose(dets[0], cam, SIZE)
        pos.append(float(np.linalg.norm(p.tvec - T[:3, 3])))
        ang.append(angle_between(p.T_cam_marker[:3, :3], T[:3, :3]))
    return {
        "found": found / n,
        "position_m": float(np.median(pos)),
        "angle_rad": float(np.median(ang)),
    }


# (z, max median position error as a fraction of z, max median angle error in degrees)
LIMITS = [(0.5, 0.003, 0.5), (1.0, 0.008, 1.0), (2.0, 0.015, 3.0)]
# the default corners (fitted to the edges): 0.0-0.1 / 0.2 / 0.7-1.0 mm, 0.03 / 0.12 / 0.18 deg
LIMITS_EDGES = [(0.5, 0.0005, 0.1), (1.0, 0.0005, 0.25), (2.0, 0.001, 0.35)]


@pytest.mark.parametrize("noise", [0.0, NOISE_SIGMA], ids=["clean", "noisy"])
@pytest.mark.parametrize("z,max_rel_pos,max_deg", LIMITS)
def test_pose_accuracy(z: float, max_rel_pos: float, max_deg: float, noise: float) -> None:
    r = accuracy(z, noise)
    assert r["found"] == 1.0
    assert r["position_m"] < max_rel_pos * z
    assert math.degrees(r["angle_rad"]) < max_deg


@pytest.mark.parametrize("noise", [0.0, NOISE_SIGMA], ids=["clean", "noisy"])
@pytest.mark.parametrize("z,max_rel_pos,max_deg", LIMITS_EDGES)
def test_pose_accuracy_with_edge_refinement(
    z: float, max_rel_pos: float, max_deg: float, noise: float
) -> None:
    r = accuracy(z, noise, refine_edges=True)
    assert r["found"] == 1.0
    assert r["position_m"] < max_rel_pos * z
    assert math.degrees(r["angle_rad"]) < max_deg


if __name__ == "__main__":
    print(f"0.10 m marker, 640x480, f=500 px, {N_POSES} poses per row, noise sigma {NOISE_SIGMA}")
    print("corners | z (m) | noise | found | median position error (mm) | median angle (deg)")
    for refine in (False, True):
        for z, _, _ in LIMITS:
            for noise in (0.0, NOISE_SIGMA):
                r = accuracy(z, noise, refine_edges=refine)
                print(
                    f"{'edges ' if refine else 'subpix'}  | {z:4.1f}  | {noise:4.1f}  |"
                    f" {r['found']:.2f}  | {1000 * r['position_m']:8.1f}"
                    f"                   | {math.degrees(r['angle_rad']):6.2f}"
                )
