"""Seed 002's follower: 5° to go, 15° to re-orient, 0.045 m reached, park within 5°."""

from __future__ import annotations

import math

import pytest

from markerservo.control.waypoint import DONE, GO, PARK, ROTATE, WaypointFollower
from markerservo.errors import MarkerServoError


def test_rotate_in_place_with_k_alpha_then_go_with_k_p() -> None:
    f = WaypointFollower([(1.0, 1.0)])
    cmd, tel = f.step((0.0, 0.0, 0.0))
    assert f.state == ROTATE
    assert cmd.v == 0.0
    assert cmd.w == pytest.approx(1.0 * math.pi / 4)  # k_α = 1, α = 45°
    assert tel["heading_error_rad"] == pytest.approx(math.pi / 4)
    # 4° off: < 5° -> GO with v = k_p·ρ saturated at 0.22, ω = 0
    th = math.pi / 4 - math.radians(4)
    cmd, tel = f.step((0.0, 0.0, th), 1.0)
    assert f.state == GO
    assert cmd.w == 0.0
    assert cmd.v == pytest.approx(0.22)  # 0.8·√2 = 1.13 -> 0.22
    assert f.transitions[-1][1:3] == (ROTATE, GO)


def test_go_speed_below_saturation_is_k_p_rho() -> None:
    f = WaypointFollower([(0.2, 0.0), (0.5, 0.0)])
    cmd, tel = f.step((0.0, 0.0, 0.0))
    assert f.state == GO
    assert cmd.v == pytest.approx(0.8 * 0.2)
    assert tel["distance_error_m"] == pytest.approx(0.2)


def test_bearing_hysteresis_between_5_and_15_degrees() -> None:
    f = WaypointFollower([(1.0, 0.0)])
    f.step((0.0, 0.0, 0.0))
    assert f.state == GO
    # 10° off while going: keep going (only > 15° re-orients)
    f.step((0.0, 0.0, math.radians(-10)))
    assert f.state == GO
    cmd, _ = f.step((0.0, 0.0, math.radians(-16)))
    assert f.state == ROTATE and cmd.v == 0.0 and cmd.w > 0
    # 10° off while rotating: keep rotating (only < 5° goes)
    f.step((0.0, 0.0, math.radians(-10)))
    assert f.state == ROTATE
    f.step((0.0, 0.0, math.radians(-4.9)))
    assert f.state == GO


def test_reached_within_0_045_m_then_next_waypoint() -> None:
    f = WaypointFollower([(1.0, 0.0), (1.0, 1.0)])
    f.step((0.0, 0.0, 0.0))
    f.step((0.95, 0.0, 0.0))  # 0.05 m: not reached
    assert f.index == 0
    cmd, _ = f.step((0.96, 0.0, 0.0))  # 0.04 m: reached, turn to the next one
    assert f.index == 1 and f.state == ROTATE
    assert cmd.v == 0.0 and cmd.w > 0


def test_park_to_goal_heading_within_5_degrees() -> None:
    f = WaypointFollower([(1.0, 0.0)], goal_heading=math.pi / 2)
    f.step((0.0, 0.0, 0.0))
    cmd, tel = f.step((0.97, 0.0, 0.0))
    assert f.state == PARK
    assert cmd.v == 0.0 and cmd.w == pytest.approx(math.pi / 2)
    assert tel["heading_error_rad"] == pytest.approx(math.pi / 2)
    f.step((0.97, 0.0, math.radians(84)))  # 6° off: still parking
    assert f.state == PARK
    cmd, _ = f.step((0.97, 0.0, math.radians(86)))
    assert f.state == DONE and f.done
    assert cmd.v == 0.0 and cmd.w == 0.0


def test_closed_loop_unicycle_reaches_and_parks() -> None:
    f = WaypointFollower([(0.5, 0.0), (0.5, 0.5), (0.0, 0.5)], goal_heading=-math.pi / 2)
    x = y = th = 0.0
    dt = 0.05
    for k in range(2000):
        cmd, _ = f.step((x, y, th), k * dt)
        if f.done:
            break
        x += cmd.v * math.cos(th) * dt
        y += cmd.v * math.sin(th) * dt
        th += cmd.w * dt
    assert f.done
    assert math.hypot(x - 0.0, y - 0.5) < 0.045
    assert abs(math.remainder(th + math.pi / 2, 2 * math.pi)) < math.radians(5)
    states = [t[2] for t in f.transitions]
    assert states.count(PARK) == 1 and states[-1] == DONE


def test_bad_inputs() -> None:
    with pytest.raises(MarkerServoError):
        WaypointFollower([])
    with pytest.raises(MarkerServoError):
        WaypointFollower([(math.nan, 0.0)])
    with pytest.raises(MarkerServoError):
        WaypointFollower([(1.0, 0.0)]).step((math.nan, 0.0, 0.0))
