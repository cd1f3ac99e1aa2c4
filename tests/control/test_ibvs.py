"""IBVS pieces against the textbook (Chaumette & Hutchinson 2006) and ViSP's definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from markerservo.control.ibvs import (
    AdaptiveGain,
    ConstantGain,
    adjoint,
    build_interaction,
    camera_jacobian,
    corner_depths,
    ibvs_law,
    interaction_matrix,
    interaction_matrix_point,
    project_normalized,
    project_twist,
    robot_law,
)
from markerservo.control.ibvs_scenarios import twist_exp
from markerservo.errors import MarkerServoError
from markerservo.pose import (
    DEFAULT_T_BASE_CAM,
    forward_camera,
    inv,
    marker_object_points,
    rot_x,
    rot_z,
    se3,
)


def test_point_interaction_matrix_entries_by_hand() -> None:
    # x = 0.2, y = -0.1, Z = 2: C&H 2006 eq. (11)
    L = interaction_matrix_point(0.2, -0.1, 2.0)
    expected = [
        [-0.5, 0.0, 0.1, -0.02, -1.04, -0.1],
        [0.0, -0.5, -0.05, 1.01, 0.02, -0.2],
    ]
    assert np.allclose(L, expected)


def test_interaction_matrix_predicts_feature_motion() -> None:
    # ds/dt = L v: compare with a finite difference of the true projection under exp(v dt)
    P = np.array([[0.1, 0.05, 0.0], [-0.1, 0.02, 0.1], [0.05, -0.1, -0.05]])
    cMo = se3(rot_x(0.2), [0.05, -0.02, 1.3])
    v = np.array([0.1, -0.05, 0.2, 0.3, -0.1, 0.4])
    s0, Z = project_normalized(cMo, P)
    dt = 1e-6
    s1, _ = project_normalized(inv(twist_exp(v, dt)) @ cMo, P)
    assert np.allclose((s1 - s0).reshape(-1) / dt, interaction_matrix(s0, Z) @ v, atol=1e-5)


def test_modes_current_desired_mean() -> None:
    s = np.array([[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.1]])
    sd = s * 0.5
    Lc = build_interaction(s, sd, 1.0, 2.0, "current")
    Ld = build_interaction(s, sd, 1.0, 2.0, "desired")
    Lm = build_interaction(s, sd, 1.0, 2.0, "mean")
    assert np.allclose(Lc, interaction_matrix(s, 1.0))
    assert np.allclose(Ld, interaction_matrix(sd, 2.0))
    assert np.allclose(Lm, 0.5 * (Lc + Ld))
    with pytest.raises(MarkerServoError):
        build_interaction(s, sd, 1.0, 2.0, "nope")  # type: ignore[arg-type]


def test_law_is_minus_lambda_pinv_L_e() -> None:
    s = np.array([[0.12, 0.1], [-0.1, 0.11], [-0.09, -0.1], [0.1, -0.1]])
    sd = np.array([[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.1]])
    out = ibvs_law(s, sd, 1.5, gain=0.5)
    e = (s - sd).reshape(-1)
    assert np.allclose(out.error, e)
    assert np.allclose(out.twist, -0.5 * np.linalg.pinv(interaction_matrix(s, 1.5)) @ e)
    assert out.gain == 0.5


def test_adaptive_gain_is_visp_formula() -> None:
    g = AdaptiveGain(4.0, 0.4, 30.0)
    a, b, c = 3.6, 30.0 / 3.6, 0.4
    assert g.value(0.0) == pytest.approx(4.0)
    assert g.value(0.1) == pytest.approx(a * math.exp(-b * 0.1) + c)
    assert g.value(1e6) == pytest.approx(0.4)
    # infinity norm of the vector
    assert g(np.array([0.01, -0.1, 0.05])) == pytest.approx(g.value(0.1))
    # slope at zero is λ'(0) in magnitude: (λ(h) - λ(0)) / h -> -30
    h = 1e-7
    assert (g.value(h) - g.value(0)) / h == pytest.approx(-30.0, rel=1e-4)
    assert ConstantGain(0.3)(np.ones(3)) == 0.3
    with pytest.raises(MarkerServoError):
        AdaptiveGain(-1.0, 0.4, 30.0)


def test_corner_depths_from_pose() -> None:
    T = se3(rot_x(math.radians(30)), [0.0, 0.0, 1.0])
    Z = corner_depths(T, 0.2)
    obj = marker_object_points(0.2)
    assert np.allclose(Z, (T[:3, :3] @ obj.T)[2] + 1.0)
    assert Z[0] != Z[3]  # tilted: top and bottom at different depths


def test_adjoint_maps_twists_consistently() -> None:
    T = se3(rot_x(0.4), [0.1, 0.2, -0.3])
    v = np.array([0.1, 0.0, 0.2, 0.05, -0.1, 0.3])
    # T exp(v) T^-1 = exp(Ad_T v)
    assert np.allclose(T @ twist_exp(v, 0.1) @ inv(T), twist_exp(adjoint(T) @ v, 0.1))


def test_projection_of_pure_yaw_camera_twist_on_seed_camera() -> None:
    # camera at the base origin looking forward: a rotation about the camera's -y axis
    # (optical y down) is a yaw to the left of the base
    cmd = project_twist(np.array([0, 0, 0, 0, -0.5, 0]), DEFAULT_T_BASE_CAM, "differential")
    assert cmd.w == pytest.approx(0.5) and cmd.v == pytest.approx(0.0, abs=1e-12)
    # moving along the optical axis is driving forward
    cmd = project_twist(np.array([0, 0, 0.2, 0, 0, 0]), DEFAULT_T_BASE_CAM, "holonomic")
    assert (cmd.v, cmd.vy, cmd.w) == pytest.approx((0.2, 0.0, 0.0))
    # optical x right is base -y
    cmd = project_twist(np.array([0.1, 0, 0, 0, 0, 0]), DEFAULT_T_BASE_CAM, "holonomic")
    assert cmd.vy == pytest.approx(-0.1)


def test_camera_jacobian_of_offset_camera_couples_yaw_and_lateral_motion() -> None:
    A = camera_jacobian(forward_camera(x=0.2), "differential")
    # yaw at ω moves a camera 0.2 m ahead sideways at 0.2·ω: optical x = -base y
    assert A[:, 1] == pytest.approx([-0.2, 0, 0, 0, -1, 0])


def test_robot_law_centres_a_marker_with_a_differential_base() -> None:
    # marker ahead and to the left: the base must turn left (ω > 0) and drive on
    T_base_cam = forward_camera(z=0.1)
    obj = marker_object_points(0.1)
    T_cam_marker = se3(rot_x(math.pi), [-0.2, 0.0, 1.0])  # optical x -0.2: left of the camera
    s, Z = project_normalized(T_cam_marker, obj)
    sd, Zd = project_normalized(se3(rot_x(math.pi), [0.0, 0.0, 0.3]), obj)
    cmd, out = robot_law(s, sd, Z, T_base_cam, "differential", Z_star=Zd)
    assert cmd.w > 0 and cmd.v > 0
    assert out.error_norm > 0


def test_bad_features() -> None:
    with pytest.raises(MarkerServoError):
        interaction_matrix_point(0.0, 0.0, -1.0)
    with pytest.raises(MarkerServoError):
        ibvs_law(np.zeros((4, 2)), np.zeros((3, 2)), 1.0)
    with pytest.raises(MarkerServoError):
        interaction_matrix(np.full((1, 2), np.nan), 1.0)


@pytest.mark.parametrize(
    ("depth", "mode"), [("pose", "current"), ("desired", "desired"), ("pose", "mean")]
)
def test_closed_loop_holonomic_base_reaches_the_desired_view(depth: str, mode: str) -> None:
    from markerservo.behaviors.synthetic import marker_observation
    from markerservo.control.ibvs import desired_marker_features, marker_ibvs_command

    # a camera level on the base at marker height sees an upright marker: a planar base
    # (vx, vy, ω) can reach the view from 0.5 m straight in front
    T_base_cam = forward_camera(0.1, 0.0, 0.2)
    up = np.array([0.0, 0.0, 1.0])
    n = np.array([math.cos(math.pi - 0.3), math.sin(math.pi - 0.3), 0.0])
    T_world_marker = se3(np.column_stack([np.cross(up, n), up, n]), [1.5, 0.3, 0.2])
    size = 0.1
    s_star, Z_star = desired_marker_features(size, se3(rot_x(math.pi), [0.0, 0.0, 0.5]))
    x = y = th = 0.0
    err = math.inf
    for _ in range(250):
        T_world_cam = se3(rot_z(th), [x, y, 0.0]) @ T_base_cam
        m = marker_observation(1, inv(T_world_cam) @ T_world_marker, T_base_cam, size)
        cmd, out = marker_ibvs_command(m, s_star, Z_star, T_base_cam, "holonomic", depth, mode, 1.0)  # type: ignore[arg-type]
        err = out.error_norm
        x += (cmd.v * math.cos(th) - cmd.vy * math.sin(th)) * 0.05
        y += (cmd.v * math.sin(th) + cmd.vy * math.cos(th)) * 0.05
        th += cmd.w * 0.05
    assert err < 1e-3
    # the camera ends 0.5 m in front of the marker, on its normal
    cam = (se3(None, [x, y, 0]) @ se3(None, [0.1 * math.cos(th), 0.1 * math.sin(th), 0]))[:2, 3]
    goal = T_world_marker[:2, 3] + 0.5 * n[:2]
    assert np.allclose(cam, goal, atol=0.01)
