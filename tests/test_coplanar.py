"""Markers seen together: IPPE branch choice and shared plane normals (markerservo.coplanar)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from markerservo.coplanar import CoplanarConfig, resolve
from markerservo.markers import Detector
from markerservo.pose import MarkerPose, estimate_poses
from tests.synthetic import Placed, pose_facing, render, test_camera

CAM = test_camera()
DET = Detector("DICT_5X5_250")


def _normal_error_deg(p: MarkerPose, T: np.ndarray) -> float:
    return math.degrees(math.acos(float(np.clip(p.T_cam_marker[:3, 2] @ T[:3, 2], -1.0, 1.0))))


def _wall(seed: int, z: float, n: int = 4) -> list[Placed]:
    """n 10 cm markers on one wall z metres away, turned ~14 deg: 17-25 px, often ambiguous."""
    rng = np.random.default_rng(seed)
    wall = pose_facing(0.0, 0.0, z, yaw=0.25 + rng.normal(0, 0.05), pitch=rng.normal(0, 0.1))
    out = []
    for k in range(n):
        T = wall.copy()
        T[:3, 3] = (wall @ np.array([(k - (n - 1) / 2) * 0.35, rng.uniform(-0.2, 0.2), 0, 1]))[:3]
        out.append(Placed("DICT_5X5_250", k, 0.1, T))
    return out


def _normal_errors(z: float, coplanar: bool, scenes: int = 12) -> np.ndarray:
    errors = []
    for seed in range(scenes):
        markers = _wall(seed, z)
        truth = {m.id: m.T_cam_marker for m in markers}
        dets = DET.detect(render(markers, CAM, noise_sigma=3.0, seed=seed), "gray")
        assert len(dets) == len(markers)
        poses = estimate_poses(dets, CAM, 0.1, coplanar=coplanar)
        errors += [_normal_error_deg(p, truth[p.id]) for p in poses]
    return np.asarray(errors)


@pytest.mark.parametrize("z", [3.0, 4.0])
def test_markers_on_one_wall_remove_each_others_flips(z: float) -> None:
    alone = _normal_errors(z, coplanar=False)
    together = _normal_errors(z, coplanar=True)
    # each marker on its own: a fifth or more flip (the normal mirrored, tens of degrees off)
    assert (alone > 10.0).mean() > 0.15
    # seen together: no flip, and the shared normal is better than each one's own
    assert together.max() < 6.0
    assert np.median(together) < 0.6 * np.median(alone)


def _pair(sep_deg: float, z: float = 0.8, seed: int = 0) -> list[Placed]:
    """Two markers 0.2 m apart, each turned sep/2 the other way (a box edge for 90)."""
    rng = np.random.default_rng(seed)
    h = math.radians(sep_deg / 2)
    return [
        Placed("DICT_5X5_250", 1, 0.1, pose_facing(-0.1, 0, z, yaw=h, pitch=rng.normal(0, 0.1))),
        Placed("DICT_5X5_250", 2, 0.1, pose_facing(0.1, 0, z, yaw=-h, pitch=rng.normal(0, 0.1))),
    ]


@pytest.mark.parametrize("sep_deg", [90.0, 20.0, 8.0])
def test_markers_on_different_surfaces_keep_their_own_normals(sep_deg: float) -> None:
    for seed in range(4):
        markers = _pair(sep_deg, seed=seed)
        truth = {m.id: m.T_cam_marker for m in markers}
        dets = DET.detect(render(markers, CAM, noise_sigma=3.0, seed=seed), "gray")
        alone = {p.id: p for p in estimate_poses(dets, CAM, 0.1, coplanar=False)}
        for p in estimate_poses(dets, CAM, 0.1):
            assert p.plane == ()
            assert np.allclose(p.T_cam_marker, alone[p.id].T_cam_marker)
            assert _normal_error_deg(p, truth[p.id]) < 2.0


def test_a_swapped_branch_is_reported_and_keeps_the_evidence() -> None:
    markers = _wall(1, 4.0)
    dets = DET.detect(render(markers, CAM, noise_sigma=3.0, seed=1), "gray")
    alone = estimate_poses(dets, CAM, 0.1, coplanar=False)
    together = estimate_poses(dets, CAM, 0.1)
    swapped = [(a, b) for a, b in zip(alone, together, strict=True) if b.choice == "coplanar"]
    assert swapped, "this scene has a flipped marker"
    for a, b in swapped:
        assert b.reprojection_error_px == a.alternative_error_px
        assert b.alternative_error_px == a.reprojection_error_px
        assert b.ambiguity > 1.0  # the chosen branch fits slightly worse than the other
        assert b.to_dict()["choice"] == "coplanar"
    for p in together:
        assert set(p.plane) == {0, 1, 2, 3}  # the four share the wall's normal


def test_one_marker_or_disabled_is_left_alone() -> None:
    markers = _wall(1, 3.0)
    dets = DET.detect(render(markers, CAM, noise_sigma=3.0, seed=1), "gray")
    alone = estimate_poses(dets, CAM, 0.1, coplanar=False)
    assert resolve(alone[:1]) == alone[:1]
    assert resolve(alone, CoplanarConfig(enabled=False)) == alone
    voted = resolve(alone, CoplanarConfig(share_normals=False))
    assert all(p.plane == () for p in voted)


def test_many_ambiguous_markers_take_the_greedy_path() -> None:
    """More than 8 two-branch markers: coordinate ascent instead of all 2^n assignments."""
    markers = _wall(2, 3.0)
    dets = DET.detect(render(markers, CAM, noise_sigma=3.0, seed=2), "gray")
    poses = estimate_poses(dets, CAM, 0.1, coplanar=False)
    assert all(p.alternative is not None for p in poses)
    many = [replace(p, detection=replace(p.detection, id=10 * k + p.id)) for k in range(3)
            for p in poses]  # fmt: skip
    out = resolve(many)
    assert len(out) == 12
    # the copies of one marker end on the same branch with the same shared normal
    for k in range(4):
        copies = [p.T_cam_marker for p in out if p.id % 10 == k]
        assert all(np.allclose(c, copies[0]) for c in copies)
