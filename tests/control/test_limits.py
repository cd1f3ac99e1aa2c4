"""The shared limits stage: saturation, acceleration limits, NaN/inf guard."""

from __future__ import annotations

import math

import pytest

from markerservo.control.limits import (
    ROBOMASTER_EP,
    TURTLEBOT3_BURGER,
    Limiter,
    RobotLimits,
    limits_for,
    saturate,
)
from markerservo.errors import MarkerServoError
from markerservo.messages import Command

NO_ACCEL = RobotLimits(0.22, 0.0, 2.84, math.inf, math.inf, math.inf, holonomic=False)


def test_turtlebot3_preset_is_seed_002() -> None:
    assert (TURTLEBOT3_BURGER.v_max, TURTLEBOT3_BURGER.w_max) == (0.22, 2.84)
    assert not TURTLEBOT3_BURGER.holonomic
    assert limits_for("TurtleBot3") is TURTLEBOT3_BURGER
    assert limits_for("robomaster-ep") is ROBOMASTER_EP and ROBOMASTER_EP.holonomic
    assert limits_for("thymio").v_max == 0.14


def test_unknown_robot_type_lists_names() -> None:
    with pytest.raises(MarkerServoError, match="turtlebot3"):
        limits_for("roomba")


def test_saturation_per_axis_as_seed_002() -> None:
    out = saturate(Command(0.5, 0.3, -4.0), TURTLEBOT3_BURGER)
    assert (out.v, out.vy, out.w) == (0.22, 0.0, -2.84)  # vy dropped: not holonomic
    out = saturate(Command(-0.5, 0.0, 4.0), TURTLEBOT3_BURGER)
    assert (out.v, out.w) == (-0.22, 2.84)
    out = saturate(Command(0.1, 0.2, 0.5), TURTLEBOT3_BURGER)
    assert (out.v, out.w) == (0.1, 0.5)


def test_holonomic_keeps_vy() -> None:
    out = saturate(Command(0.1, 0.9, 0.0), ROBOMASTER_EP)
    assert out.vy == ROBOMASTER_EP.vy_max


def test_acceleration_limit_against_previous_command() -> None:
    lim = Limiter(TURTLEBOT3_BURGER)  # a_max 2.5 m/s², alpha_max 3.2 rad/s²
    out = lim.apply(Command(0.22, 0.0, 2.84), dt=0.02)
    assert out.v == pytest.approx(0.05)  # 2.5 · 0.02
    assert out.w == pytest.approx(0.064)  # 3.2 · 0.02
    out = lim.apply(Command(0.22, 0.0, 2.84), dt=0.02)
    assert out.v == pytest.approx(0.10)
    out = lim.apply(Command(0.22, 0.0, 2.84), dt=1.0)
    assert out.v == pytest.approx(0.22) and out.w == pytest.approx(2.84)
    out = lim.apply(Command(0.0, 0.0, 0.0), dt=0.04)  # deceleration is limited too
    assert out.v == pytest.approx(0.12)
    lim.reset()
    assert lim.apply(Command(0.22), dt=0.02).v == pytest.approx(0.05)


def test_dt_zero_allows_no_change() -> None:
    lim = Limiter(TURTLEBOT3_BURGER)
    assert lim.apply(Command(0.2, 0.0, 1.0), 0.0) == Command.stop()


@pytest.mark.parametrize(
    "cmd", [Command(math.nan, 0, 0), Command(0, math.inf, 0), Command(0, 0, -math.inf)]
)
def test_nan_or_inf_becomes_a_stop_and_stays_finite(cmd: Command) -> None:
    lim = Limiter(NO_ACCEL)
    lim.apply(Command(0.2, 0, 1.0), 0.1)
    out = lim.apply(cmd, 0.1)
    assert out == Command.stop()
    assert lim.guard_trips == 1
    # the next finite command starts from rest
    nxt = lim.apply(Command(0.1, 0, 0.5), 0.1)
    assert nxt.is_finite() and nxt.v == pytest.approx(0.1)


def test_nan_dt_is_a_stop_and_negative_dt_an_error() -> None:
    lim = Limiter(NO_ACCEL)
    assert lim.apply(Command(0.1), math.nan) == Command.stop()
    with pytest.raises(MarkerServoError):
        lim.apply(Command(0.1), -0.1)


def test_gripper_passes_through_including_on_a_guarded_stop() -> None:
    lim = Limiter(ROBOMASTER_EP)
    assert lim.apply(Command(0.1, 0, 0, "close"), 0.1).gripper == "close"
    assert lim.apply(Command(math.nan, 0, 0, "open"), 0.1).gripper == "open"
    assert lim.apply(Command(0.1), 0.1).gripper is None


def test_bad_limits_rejected() -> None:
    with pytest.raises(MarkerServoError):
        RobotLimits(-1, 0, 1, 1, 1, 1, False)
    with pytest.raises(MarkerServoError):
        RobotLimits(math.nan, 0, 1, 1, 1, 1, False)
