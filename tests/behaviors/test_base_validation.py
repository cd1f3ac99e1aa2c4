"""Behaviour parameters are checked when the behaviour is built: a value that would widen
the seeds' stop bands, disable a limit or make no sense is one clear ParameterError."""

from __future__ import annotations

import pytest

from markerservo.behaviors import make_behavior
from markerservo.errors import ParameterError

BAD = [
    # chase: the stop band and its margins (seed 000: 5 cm / 10 deg)
    ("chase", {"stop_margin": -1.0}, "stop_margin must be >= 0"),
    ("chase", {"stop_margin": 0.05}, "stop_margin must be >= 0 and < stop_distance"),
    ("chase", {"stop_angle_margin": -0.1}, "stop_angle_margin"),
    ("chase", {"stop_distance": 0.3}, "within seed 000's band"),
    ("chase", {"stop_angle": 0.5}, "within seed 000's band"),
    ("chase", {"k_lin": 0.0}, "k_lin must be > 0"),
    ("chase", {"v_max": 0.0}, "v_max must be > 0"),
    ("chase", {"max_stale_time": 5.0}, "max_stale_time must be between 0 and 1"),
    ("chase", {"target_id": -3}, "marker ids must be integers >= 0"),
    ("chase", {"search_w": 0.0}, "search_w"),
    # search-and-stop
    ("search-and-stop", {"max_stale_time": -0.1}, "max_stale_time"),
    ("search-and-stop", {"lost_timeout": float("inf")}, "lost_timeout"),
    ("search-and-stop", {"target_id": -1}, "marker ids"),
    # pick-and-follow
    ("pick-and-follow", {"search_w": 0.0}, "search_w"),
    ("pick-and-follow", {"max_stale_time": 2.0}, "max_stale_time"),
    ("pick-and-follow", {"approach_distance": -0.1}, "approach_distance must be > 0"),
    ("pick-and-follow", {"thymio_id": 55}, "must differ"),
    ("pick-and-follow", {"align_offset": "0,0.05"}, "(x, y, z)"),
    # overhead-nav (seed 002: 5 cm / 5 deg)
    ("overhead-nav", {"reach_tolerance": 0.1}, "within seed 002's band"),
    ("overhead-nav", {"park_tolerance": 0.2}, "within seed 002's band"),
    ("overhead-nav", {"align_tolerance": 0.5}, "align_tolerance must be > 0 and < realign"),
    ("overhead-nav", {"robot_id": 1}, "must differ"),
    ("overhead-nav", {"max_stale_time": 3.0}, "max_stale_time"),
]


@pytest.mark.parametrize(
    ("behavior", "params", "match"), BAD, ids=[f"{b}-{next(iter(p))}" for b, p, _ in BAD]
)
def test_bad_parameters_are_one_clear_error(behavior: str, params: dict, match: str) -> None:
    with pytest.raises(ParameterError) as exc:
        make_behavior(behavior, **params)
    msg = str(exc.value)
    assert match in msg and "\n" not in msg
    assert msg.startswith(behavior)


@pytest.mark.parametrize(
    "behavior", ["chase", "search-and-stop", "pick-and-follow", "overhead-nav"]
)
def test_the_defaults_and_tighter_bands_are_accepted(behavior: str) -> None:
    make_behavior(behavior)
    if behavior == "chase":
        make_behavior("chase", stop_distance=0.03, stop_margin=0.0, stop_angle=0.1)
    if behavior == "overhead-nav":
        make_behavior("overhead-nav", reach_tolerance=0.03, park_tolerance=0.02)


def test_an_unknown_or_uncoercible_parameter_is_a_parameter_error() -> None:
    with pytest.raises(ParameterError, match="no parameter"):
        make_behavior("chase", d_desird=0.3)
    with pytest.raises(ParameterError, match="cannot use"):
        make_behavior("chase", d_desired="near")
