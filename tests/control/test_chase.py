"""Seed 000 eqs. (2)-(7) pinned with numbers computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from markerservo.control.chase import ChaseParams, chase_command, seed_robot_coordinates
from markerservo.errors import MarkerServoError
from markerservo.pose import DEFAULT_T_BASE_CAM, forward_camera, se3


def test_seed_mapping_and_hand_computed_command() -> None:
    # t = (0.3, 0, 1.2): x_R = 1.2, y_R = -0.3 (eqs. 2-3), e_d = 1.2 - 0.2 = 1.0 (eq. 5)
    x_r, y_r = seed_robot_coordinates([0.3, 0.0, 1.2])
    assert (x_r, y_r) == (1.2, -0.3)
    out = chase_command((x_r, y_r), ChaseParams(k_lin=0.1, k_ang=1.0))
    assert out.e_d == pytest.approx(1.0)
    assert out.e_theta == pytest.approx(math.atan2(-0.3, 1.2))  # -0.24498 rad
    assert out.e_theta == pytest.approx(-0.244979, abs=1e-6)
    assert out.command.v == pytest.approx(0.1)  # k_lin·e_d = 0.1, under 0.22
    assert out.command.w == pytest.approx(-0.244979, abs=1e-6)
    assert out.command.vy == 0.0
    assert not out.at_goal


def test_general_path_through_T_base_cam_equals_seed_mapping() -> None:
    T_base_marker = DEFAULT_T_BASE_CAM @ se3(None, [0.3, 0.0, 1.2])
    a = chase_command(T_base_marker)
    b = chase_command((1.2, -0.3))
    assert a.command == b.command and a.e_d == pytest.approx(b.e_d)


def test_camera_mounted_ahead_of_the_base_adds_its_offset() -> None:
    T_base_marker = forward_camera(x=0.1) @ se3(None, [0.0, 0.0, 1.0])
    out = chase_command(T_base_marker)
    assert out.e_d == pytest.approx(1.1 - 0.2)
    assert out.e_theta == pytest.approx(0.0)


def test_linear_saturation_at_seed_limit() -> None:
    # default k_lin = 0.5: e_d = 1.0 -> 0.5 m/s, saturated to 0.22
    out = chase_command((1.2, 0.0))
    assert out.command.v == pytest.approx(0.22)
    assert out.command.w == pytest.approx(0.0)


def test_angular_saturation_at_seed_limit() -> None:
    # marker beside the robot: e_θ = atan2(1, 0.5) = 1.107 rad; k_ang = 5 -> 5.54 -> 2.84
    out = chase_command((0.5, 1.0), ChaseParams(k_ang=5.0))
    assert out.e_theta == pytest.approx(1.1071487, abs=1e-6)
    assert out.command.w == pytest.approx(2.84)
    out = chase_command((0.5, -1.0), ChaseParams(k_ang=5.0))
    assert out.command.w == pytest.approx(-2.84)


def test_no_reverse_when_too_close_but_still_turns() -> None:
    # x_R = 0.1 < d_desired: e_d = -0.1 -> v = 0 (seed), but e_θ = atan2(0.05, 0.1) is large
    out = chase_command((0.1, 0.05))
    assert out.e_d == pytest.approx(-0.1)
    assert out.command.v == 0.0
    assert out.command.w == pytest.approx(math.atan2(0.05, 0.1))
    assert not out.at_goal


def test_stop_condition_inside_5cm_and_10deg() -> None:
    # x_R = 0.24: e_d = 0.04 < 0.05; e_θ = atan2(0.03, 0.24) = 7.1° < 10° -> stop
    out = chase_command((0.24, 0.03))
    assert out.at_goal
    assert out.command.v == 0.0 and out.command.w == 0.0


@pytest.mark.parametrize(
    "xy",
    [
        (0.26, 0.0),  # e_d = 0.06 > 0.05
        (0.22, 0.05),  # e_θ = atan2(0.05, 0.22) = 12.8° > 10°
    ],
)
def test_stop_condition_is_not_met_just_outside(xy: tuple[float, float]) -> None:
    out = chase_command(xy)
    assert not out.at_goal
    assert out.command.v != 0.0 or out.command.w != 0.0


def test_every_number_is_a_parameter() -> None:
    p = ChaseParams(d_desired=0.5, stop_distance=0.2, stop_angle=math.radians(30), v_max=1.0)
    assert chase_command((0.65, 0.0), p).at_goal  # e_d = 0.15 < 0.2
    assert chase_command((3.0, 0.0), p).command.v == pytest.approx(1.0)


def test_defaults_are_the_seeds() -> None:
    p = ChaseParams()
    assert (p.d_desired, p.v_max, p.w_max, p.stop_distance) == (0.2, 0.22, 2.84, 0.05)
    assert p.stop_angle == pytest.approx(math.radians(10))


@pytest.mark.parametrize("bad", [(math.nan, 0.0), (1.0, math.inf), np.full((4, 4), np.nan)])
def test_non_finite_target_is_an_error_not_a_command(bad: object) -> None:
    with pytest.raises(MarkerServoError):
        chase_command(bad)  # type: ignore[arg-type]


def test_bad_params_rejected() -> None:
    with pytest.raises(MarkerServoError):
        ChaseParams(k_lin=-1.0)
    with pytest.raises(MarkerServoError):
        chase_command(np.zeros(3))  # type: ignore[arg-type]
