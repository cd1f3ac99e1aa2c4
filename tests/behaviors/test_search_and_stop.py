"""Seed 000 task 2: rotate, stop at once on a marker, resume when it leaves, stop again."""

from __future__ import annotations

import numpy as np
import pytest

from markerservo.behaviors import BEHAVIORS, make_behavior
from markerservo.behaviors.search_and_stop import SEARCH, STOPPED, SearchAndStop
from markerservo.behaviors.synthetic import observation
from markerservo.errors import MarkerServoError
from markerservo.pose import rot_x, se3

AHEAD = se3(rot_x(np.pi), [0.1, 0.0, 1.0])


def test_take_the_marker_away_and_bring_it_back() -> None:
    b = make_behavior("search-and-stop")
    assert b.state == SEARCH and not b.done
    cmd = b.step(observation(0.0))
    assert cmd.v == 0.0 and cmd.w == pytest.approx(0.5)  # rotate in place
    cmd = b.step(observation(0.1, {7: AHEAD}))
    assert b.state == STOPPED
    assert cmd.v == 0.0 and cmd.w == 0.0  # stopped at once, on the first frame
    assert b.telemetry()["target_id"] == 7
    assert b.telemetry()["heading_error_rad"] == pytest.approx(np.arctan2(-0.1, 1.0))
    cmd = b.step(observation(0.2, {7: AHEAD}))
    assert cmd.w == 0.0
    cmd = b.step(observation(0.3))  # marker taken away
    assert b.state == SEARCH and cmd.w == pytest.approx(0.5)
    cmd = b.step(observation(0.4))
    assert cmd.w == pytest.approx(0.5)
    cmd = b.step(observation(0.5, {7: AHEAD}))  # brought back
    assert b.state == STOPPED and cmd.w == 0.0
    events = b.pop_events()
    assert [(e.from_state, e.to_state) for e in events] == [
        (SEARCH, STOPPED),
        (STOPPED, SEARCH),
        (SEARCH, STOPPED),
    ]
    assert [e.t for e in events] == [0.1, 0.3, 0.5]
    assert b.pop_events() == []
    assert not b.done


def test_no_new_frame_keeps_the_state() -> None:
    b = SearchAndStop()
    b.step(observation(0.0, {7: AHEAD}))
    assert b.state == STOPPED
    cmd = b.step(observation(0.05, image_seen=False))  # no image, not "marker lost"
    assert b.state == STOPPED and cmd.w == 0.0
    b.step(observation(0.1))
    assert b.state == SEARCH
    cmd = b.step(observation(0.15, image_seen=False))
    assert b.state == SEARCH and cmd.w == pytest.approx(0.5)  # fresh: keep turning
    cmd = b.step(observation(1.0, image_seen=False))
    assert cmd.w == 0.0  # camera silent for 0.9 s > max_stale_time: stop


def test_target_id_filters_other_markers() -> None:
    b = make_behavior("search-and-stop", target_id=3, search_w=-0.3)
    cmd = b.step(observation(0.0, {7: AHEAD}))
    assert b.state == SEARCH and cmd.w == pytest.approx(-0.3)
    b.step(observation(0.1, {7: AHEAD, 3: AHEAD}))
    assert b.state == STOPPED


def test_nan_pose_counts_as_not_seen() -> None:
    b = SearchAndStop()
    cmd = b.step(observation(0.0, {7: np.full((4, 4), np.nan)}))
    assert b.state == SEARCH and cmd.is_finite()


def test_registry_and_param_errors() -> None:
    assert {"search-and-stop", "chase", "pick-and-follow"} <= set(BEHAVIORS)
    with pytest.raises(MarkerServoError, match="choose one of"):
        make_behavior("dance")
    with pytest.raises(MarkerServoError, match=r"valid: .*search_w"):
        make_behavior("search-and-stop", speed=1.0)
    with pytest.raises(MarkerServoError, match="search_w"):
        make_behavior("search-and-stop", search_w="fast")
    b = make_behavior("search_and_stop", search_w="0.25", target_id="none")
    assert b.params.search_w == 0.25 and b.params.target_id is None
    assert make_behavior("search-and-stop", target_id="5").params.target_id == 5


def test_target_selection_by_id_or_nearest() -> None:
    from markerservo.behaviors import select_target

    near, far = se3(None, [0.0, 0.0, 0.5]), se3(None, [0.0, 0.0, 2.0])
    obs = observation(0.0, {55: far, 56: near, 57: se3(None, [0.0, 0.0, 1.0])})
    assert select_target(obs).id == 56  # type: ignore[union-attr]
    assert select_target(obs, 55).id == 55  # type: ignore[union-attr]
    assert select_target(obs, 99) is None
    assert select_target(obs, None, {55, 57}).id == 57  # type: ignore[union-attr]
    bad = observation(0.0, {56: np.full((4, 4), np.nan), 55: far})
    assert select_target(bad).id == 55  # type: ignore[union-attr]


def test_lost_timeout_filters_a_missed_detection() -> None:
    b = make_behavior("search-and-stop", lost_timeout=0.25)
    b.step(observation(0.0, {7: AHEAD}))
    cmd = b.step(observation(0.1))  # one missed frame
    assert b.state == STOPPED and cmd.w == 0.0
    b.step(observation(0.2, {7: AHEAD}))
    b.step(observation(0.3))
    cmd = b.step(observation(0.5))  # gone for 0.3 s
    assert b.state == SEARCH and cmd.w == pytest.approx(0.5)
