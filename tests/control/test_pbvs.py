"""PBVS (seed 001): tool frame to a goal offset in front of the marker, planar laws."""

from __future__ import annotations

import math

import numpy as np
import pytest

from markerservo.control.pbvs import (
    PbvsParams,
    PlanarError,
    differential_command,
    goal_in_front_of_marker,
    goal_to_cam,
    holonomic_command,
    pbvs_twist,
    planar_error,
)
from markerservo.errors import MarkerServoError
from markerservo.pose import DEFAULT_T_BASE_CAM, forward_camera, inv, rot_x, rot_z, se3

FACING = rot_x(math.pi)  # marker seen face-on by an optical frame


def world_marker(x: float, y: float, normal_heading: float) -> np.ndarray:
    """Upright marker at (x, y, 0.1) whose face normal (marker z) points at ``normal_heading``."""
    z = np.array([math.cos(normal_heading), math.sin(normal_heading), 0.0])
    yax = np.array([0.0, 0.0, 1.0])
    R = np.column_stack([np.cross(yax, z), yax, z])
    return se3(R, [x, y, 0.1])


def planar(x: float, y: float, th: float) -> np.ndarray:
    return se3(rot_z(th), [x, y, 0.0])


def test_face_on_marker_error_by_hand() -> None:
    T_cam_marker = se3(FACING, [0.0, 0.0, 1.0])
    err = planar_error(DEFAULT_T_BASE_CAM, T_cam_marker, goal_in_front_of_marker((0, 0, 0.3)))
    assert (err.x, err.y, err.yaw) == pytest.approx((0.7, 0.0, 0.0), abs=1e-12)
    # seed 001 offset (0, 0.05, 0.32): the 5 cm is height, unreachable for a base
    err = planar_error(DEFAULT_T_BASE_CAM, T_cam_marker, goal_in_front_of_marker())
    assert (err.x, err.y, err.yaw) == pytest.approx((0.68, 0.0, 0.0), abs=1e-12)


def test_tool_frame_ahead_of_camera_shortens_the_approach() -> None:
    T_cam_tool = se3(None, [0.0, 0.07, 0.12])  # 7 cm below, 12 cm ahead of the camera
    T_cam_marker = se3(FACING, [0.0, 0.0, 1.0])
    err = planar_error(
        DEFAULT_T_BASE_CAM, T_cam_marker, goal_in_front_of_marker((0, 0, 0.3)), T_cam_tool
    )
    assert err.x == pytest.approx(0.58)
    assert err.y == pytest.approx(0.0, abs=1e-12)


def test_turned_marker_error_by_hand() -> None:
    # robot at the origin; marker at (1, 0.3) facing back towards -x turned by 20°
    phi = math.radians(20)
    T_base_marker = world_marker(1.0, 0.3, math.pi + phi)
    T_base_cam = forward_camera(0.05, 0.0, 0.2)
    T_cam_marker = inv(T_base_cam) @ T_base_marker
    err = planar_error(T_base_cam, T_cam_marker, goal_in_front_of_marker((0, 0, 0.4)))
    # goal: 0.4 m out along the normal, looking back along it -> heading φ
    gx, gy = 1.0 + 0.4 * math.cos(math.pi + phi), 0.3 + 0.4 * math.sin(math.pi + phi)
    assert err.yaw == pytest.approx(phi)
    # base displacement: rotate by φ, then the camera (0.05 ahead) lands on the goal
    assert err.x == pytest.approx(gx - 0.05 * math.cos(phi))
    assert err.y == pytest.approx(gy - 0.05 * math.sin(phi))


def test_holonomic_law_and_direction_preserving_bound() -> None:
    cmd = holonomic_command(PlanarError(0.4, -0.2, 0.1), PbvsParams(lambda_t=0.5, lambda_r=0.8))
    assert (cmd.v, cmd.vy, cmd.w) == pytest.approx((0.2, -0.1, 0.08))
    cmd = holonomic_command(PlanarError(4.0, -2.0, 0.0), PbvsParams(v_max=0.1))
    assert math.hypot(cmd.v, cmd.vy) == pytest.approx(0.1)
    assert cmd.v / cmd.vy == pytest.approx(-2.0)


def _simulate(
    holonomic: bool, start: tuple[float, float, float], steps: int = 600
) -> tuple[float, float, float]:
    T_world_marker = world_marker(2.0, 0.5, math.pi + math.radians(15))
    T_base_cam = forward_camera(0.1, 0.0, 0.2)
    goal = goal_in_front_of_marker((0, 0, 0.5))
    x, y, th = start
    dt = 0.05
    p = PbvsParams()
    err = PlanarError(math.nan, math.nan, math.nan)
    for _ in range(steps):
        T_cam_marker = inv(planar(x, y, th) @ T_base_cam) @ T_world_marker
        err = planar_error(T_base_cam, T_cam_marker, goal)
        cmd = holonomic_command(err, p) if holonomic else differential_command(err, p)
        x += (cmd.v * math.cos(th) - cmd.vy * math.sin(th)) * dt
        y += (cmd.v * math.sin(th) + cmd.vy * math.cos(th)) * dt
        th += cmd.w * dt
    return err.x, err.y, err.yaw


@pytest.mark.parametrize("holonomic", [True, False])
def test_closed_loop_reaches_the_goal_pose(holonomic: bool) -> None:
    ex, ey, eyaw = _simulate(holonomic, (0.0, -0.3, 0.4))
    assert math.hypot(ex, ey) < 0.01
    assert abs(eyaw) < math.radians(2)


def test_differential_reverses_onto_a_goal_behind() -> None:
    cmd = differential_command(PlanarError(-0.5, 0.0, 0.0))
    assert cmd.v < 0 and cmd.w == pytest.approx(0.0, abs=1e-12)
    cmd = differential_command(PlanarError(-0.5, 0.0, 0.0), PbvsParams(allow_reverse=False))
    assert cmd.v > 0 and abs(cmd.w) > 0  # turns round instead


def test_six_dof_twist_straight_line_law() -> None:
    v = pbvs_twist(se3(None, [0.0, 0.0, -0.5]), lam=0.5)
    assert v == pytest.approx([0, 0, 0.25, 0, 0, 0])
    v = pbvs_twist(se3(rot_z(0.2)), lam=1.0)
    assert v == pytest.approx([0, 0, 0, 0, 0, -0.2])
    # T_goal_cam of a camera already at the goal is the identity
    T_cam_marker = se3(FACING, [0.0, 0.0, 0.3])
    assert goal_to_cam(T_cam_marker, goal_in_front_of_marker((0, 0, 0.3))) == pytest.approx(
        np.eye(4)
    )


def test_non_finite_inputs_raise() -> None:
    with pytest.raises(MarkerServoError):
        planar_error(DEFAULT_T_BASE_CAM, np.full((4, 4), np.nan), goal_in_front_of_marker())
    with pytest.raises(MarkerServoError):
        holonomic_command(PlanarError(math.nan, 0, 0))


def test_goal_above_a_flat_marker_uses_the_image_up_axis() -> None:
    # a marker lying flat 1 m ahead, its y axis pointing forward; the goal looks down on it
    T_base_marker = se3(np.eye(3), [1.0, 0.0, 0.0])
    T_cam_marker = inv(DEFAULT_T_BASE_CAM) @ T_base_marker
    err = planar_error(DEFAULT_T_BASE_CAM, T_cam_marker, goal_in_front_of_marker((0, 0, 0.3)))
    assert err.x == pytest.approx(1.0)
    assert err.yaw == pytest.approx(math.pi / 2)  # image-up (-y of goal = marker +y) is +y base
