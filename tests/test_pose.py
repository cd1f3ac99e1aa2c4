"""Pose from corners (IPPE square) and the optical -> robot frame, on rendered markers;
marker sizes and the default camera mount."""

from __future__ import annotations

import math

import numpy as np
import pytest

from markerservo.errors import MarkerServoError
from markerservo.markers import Detector
from markerservo.perception import Perception
from markerservo.pose import (
    DEFAULT_T_BASE_CAM,
    MarkerSizes,
    angle_between,
    estimate_pose,
    estimate_poses,
    forward_camera,
    from_rvec_tvec,
    inv,
    rot_z,
    se3,
)
from tests.synthetic import Placed, pose_facing, render, render_one, test_camera

CAM = test_camera()


def test_both_ippe_solutions_are_kept_and_the_best_is_the_true_one() -> None:
    T = pose_facing(0.04, -0.03, 0.6, roll=0.4, pitch=0.5, yaw=-0.3)
    img, _ = render_one("DICT_5X5_250", 7, 0.1, T)
    (det,) = Detector().detect(img, "gray")
    p = estimate_pose(det, CAM, 0.1)
    assert p.alternative is not None
    assert p.reprojection_error_px < 0.3 < p.alternative_error_px
    assert np.linalg.norm(p.tvec - T[:3, 3]) < 0.003
    assert math.degrees(angle_between(p.T_cam_marker[:3, :3], T[:3, :3])) < 1.0
    # The flipped solution is the ambiguous mirror: far from the truth in rotation.
    assert math.degrees(angle_between(p.alternative[:3, :3], T[:3, :3])) > 20.0
    assert 0.0 < p.ambiguity < 1.0


def test_a_small_far_frontal_marker_is_more_ambiguous_than_a_near_tilted_one() -> None:
    def ambiguity(T: np.ndarray) -> float:
        img, _ = render_one("DICT_5X5_250", 7, 0.1, T)
        (det,) = Detector().detect(img, "gray")
        return estimate_pose(det, CAM, 0.1).ambiguity

    assert ambiguity(pose_facing(0.0, 0.0, 2.0, pitch=0.1)) > ambiguity(
        pose_facing(0.0, 0.0, 0.5, pitch=0.6)
    )


def test_distance_bearing_and_rvec_tvec() -> None:
    T = pose_facing(-0.2, 0.05, 1.0, yaw=0.3)
    img, _ = render_one("DICT_5X5_250", 2, 0.1, T)
    (det,) = Detector().detect(img, "gray")
    p = estimate_pose(det, CAM, 0.1)
    assert p.distance == pytest.approx(np.linalg.norm(T[:3, 3]), abs=0.01)
    assert p.bearing == pytest.approx(math.atan2(0.2, 1.0), abs=0.005)  # marker to the left
    assert np.allclose(from_rvec_tvec(p.rvec, p.tvec), p.T_cam_marker, atol=1e-9)
    d = p.to_dict()
    assert d["bearing_deg"] == pytest.approx(math.degrees(p.bearing), abs=1e-3)
    assert d["distance_m"] == pytest.approx(p.distance, abs=1e-5)


def test_marker_size_per_id_and_range() -> None:
    """Three markers of 0.05, 0.10 and 0.15 m at known depths: each needs its own size."""
    placed = [
        Placed("DICT_5X5_250", 3, 0.05, pose_facing(-0.25, 0.0, 0.8)),
        Placed("DICT_5X5_250", 56, 0.10, pose_facing(0.0, 0.0, 1.0)),
        Placed("DICT_5X5_250", 74, 0.15, pose_facing(0.35, 0.0, 1.2)),
    ]
    img = render(placed)
    sizes = MarkerSizes.parse("0.05,55-57=0.10,74=0.15")
    poses = estimate_poses(Detector().detect(img, "gray"), CAM, sizes)
    assert [p.id for p in poses] == [3, 56, 74]
    for p, m in zip(poses, placed, strict=True):
        assert p.size == m.size
        assert p.tvec == pytest.approx(m.T_cam_marker[:3, 3], abs=0.01)
    # One size for all would scale the other two distances by the size ratio.
    wrong = estimate_poses(Detector().detect(img, "gray"), CAM, 0.05)
    assert wrong[2].distance == pytest.approx(poses[2].distance / 3, rel=1e-6)


def test_default_mount_gives_seed_000_x_R_t_z_and_y_R_minus_t_x() -> None:
    T = pose_facing(0.15, 0.02, 0.9, yaw=0.2)
    img, _ = render_one("DICT_5X5_250", 9, 0.1, T)
    obs, _ = Perception(CAM, sizes=MarkerSizes(0.1)).observe(img, t=1.5, color="gray")
    m = obs.find(9)
    assert m is not None and m.stamp == 1.5
    t = m.T_cam_marker[:3, 3]
    assert (m.x_R, m.y_R) == pytest.approx((t[2], -t[0]), abs=1e-12)
    assert m.bearing == pytest.approx(math.atan2(-t[0], t[2]), abs=1e-12)
    assert (m.x_R, m.y_R) == pytest.approx((0.9, -0.15), abs=0.01)


def test_a_raised_pitched_camera_puts_the_marker_where_it_is_on_the_robot() -> None:
    # Camera 0.1 m ahead of base_link, 0.25 m up, pitched 20 deg down; the marker stands on
    # the floor-level plane 1 m ahead, 0.2 m to the left, turned 30 deg towards the robot.
    T_base_cam = forward_camera(0.1, 0.0, 0.25, pitch=math.radians(20))
    R_face = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # z to the robot
    T_base_marker = se3(rot_z(math.radians(30)) @ R_face, [1.0, 0.2, 0.05])
    T_cam_marker = inv(T_base_cam) @ T_base_marker
    img = render([Placed("DICT_5X5_250", 21, 0.1, T_cam_marker)])
    perception = Perception(CAM, sizes=MarkerSizes(0.1), T_base_cam=T_base_cam)
    obs, dets = perception.observe(img, t=0.0, color="gray")
    m = obs.find(21)
    assert m is not None, dets
    assert m.T_base_marker[:3, 3] == pytest.approx(T_base_marker[:3, 3], abs=0.01)
    assert math.degrees(angle_between(m.T_base_marker[:3, :3], T_base_marker[:3, :3])) < 2.0
    assert m.bearing == pytest.approx(math.atan2(0.2, 1.0), abs=0.01)


# --- frame and size contracts ----------------------------------------------------------


def test_default_camera_mount_reduces_to_seed_000_mapping() -> None:
    # Seed 000 eqs. (2)-(3): x_R = t_z, y_R = -t_x for a forward camera at the base origin.
    T_cam_marker = se3(None, [0.3, -0.1, 1.5])
    T_base_marker = DEFAULT_T_BASE_CAM @ T_cam_marker
    assert T_base_marker[0, 3] == pytest.approx(1.5)
    assert T_base_marker[1, 3] == pytest.approx(-0.3)
    assert math.atan2(T_base_marker[1, 3], T_base_marker[0, 3]) == pytest.approx(
        math.atan2(-0.3, 1.5)
    )


def test_marker_sizes_by_id_and_range() -> None:
    s = MarkerSizes.parse("0.1,74=0.15,55-57=0.04")
    assert (s.size_for(1), s.size_for(74), s.size_for(56)) == (0.1, 0.15, 0.04)
    with pytest.raises(MarkerServoError):
        MarkerSizes.parse("0.1,x=3")
    with pytest.raises(MarkerServoError):
        MarkerSizes(-1.0)


def test_marker_size_default_with_overrides() -> None:
    s = MarkerSizes.with_overrides(0.1, "74=0.15,55-57=0.04")
    assert (s.size_for(1), s.size_for(74), s.size_for(55)) == (0.1, 0.15, 0.04)
    assert MarkerSizes.with_overrides(0.1, "0.2,74=0.15").size_for(3) == 0.2  # a bare number wins
    assert MarkerSizes.with_overrides(0.08).size_for(9) == 0.08
