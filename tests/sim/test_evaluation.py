"""The ground-truth judge (markerservo.sim.evaluation): success is what truly happened."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import pytest

from markerservo.behaviors import Behavior, ChaseBehavior, Goal
from markerservo.cli import main
from markerservo.messages import Command, Observation
from markerservo.runner import RunConfig, run


class Boastful(ChaseBehavior):
    """A chase that declares success on the first frame it sees the marker, wherever it is."""

    name = "boastful-chase"

    def _step(self, obs: Observation) -> Command:
        cmd = super()._step(obs)
        if obs.markers:
            self._finish(True, "STOPPED", "I am there")
            return Command.stop()
        return cmd


def test_a_behaviour_that_only_believes_it_arrived_fails(tmp_path: Path) -> None:
    m = run(RunConfig("chase", "chase", duration=20.0, out_dir=tmp_path, video=False),
            behavior=Boastful()).metrics  # fmt: skip
    assert m["behaviour_success"] is True
    assert m["success"] is False
    assert abs(m["true_final_distance_error_m"]) > 0.05
    assert m["judge"].startswith("truly ") and "from the stand-off point" in m["judge"]
    assert "the behaviour reported success: I am there" in m["reason"]
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    judge = [e for e in events if e["kind"] == "judge"]
    assert len(judge) == 1 and judge[0]["success"] is False and judge[0]["behaviour_success"]
    assert json.loads((tmp_path / "metrics.json").read_text())["success"] is False


def test_pick_and_follow_that_never_grasps_reports_failure(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Seed 001 hand-over with the jaws aligned 11 cm out and a 4 cm approach: the box is
    never lifted; the behaviour still believes it released it (the issue's case)."""
    code = main(["sim", "pick-and-follow", "--no-video", "--out", str(tmp_path),
                 "-p", "align_offset=0,0.05,0.11", "-p", "approach_distance=0.04"])  # fmt: skip
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["behaviour_success"] is True and m["success"] is False, m["reason"]
    assert m["judge"] == "no box was ever lifted"
    assert code == 3  # ran; the goal was not reached
    out = " ".join(capsys.readouterr().err.split())
    assert "judged on ground truth: the behaviour believed it succeeded" in out


def test_chase_with_a_negative_stop_margin_is_refused_before_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The issue's other case: stop_margin=-1 used to stop 1.02 m off and report success;
    it widens the stop band, so it is now a one-line error and no run directory."""
    code = main(["sim", "chase", "--no-video", "--out", str(tmp_path / "run"),
                 "-p", "stop_margin=-1"])  # fmt: skip
    assert code == 1  # a bad parameter: refused before the run
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "stop_margin" in err[0] and "widens the stop band" in err[0]
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("behavior", "scene"),
    [("chase", "chase"), ("search-and-stop", "search"), ("overhead-nav", "overhead_arena")],
)
def test_the_built_in_runs_are_judged_successful_on_the_truth(behavior: str, scene: str) -> None:
    m = run(RunConfig(behavior, scene, duration=60.0, out_dir=None)).metrics
    assert m["success"] is True and m["behaviour_success"] is True, m["judge"]
    assert m["judge"].startswith(("truly", "stopped with marker"))
    if behavior == "search-and-stop":  # where the marker truly is: inside the 62.2 deg view
        assert abs(m["true_final_bearing_deg"]) < 31.1


@dataclass(frozen=True)
class NoParams:
    pass


class Unjudged(Behavior[NoParams]):
    name = "unjudged"
    params_type = NoParams

    def _step(self, obs: Observation) -> Command:
        self._finish(True, "DONE", "nothing to do")
        return Command.stop()


def test_a_goal_the_judge_does_not_know_keeps_the_behaviours_word() -> None:
    assert Unjudged().goal() == Goal()
    m = run(RunConfig("chase", "chase", duration=1.0, out_dir=None), behavior=Unjudged()).metrics
    assert m["success"] is True and m["judge"] == "the behaviour's goal is not judged"


def test_search_and_stop_standing_still_with_nothing_in_view_fails() -> None:
    """A search that stops turning (search_w tiny) with the marker behind it."""

    class Lazy(Behavior[NoParams]):
        name = "lazy"
        params_type = NoParams

        def goal(self) -> Goal:
            return Goal("stop_in_view")

        def _step(self, obs: Observation) -> Command:
            self._go("STOPPED", "resting")
            return Command.stop()

    m = run(RunConfig("search-and-stop", "search", duration=5.0, out_dir=None, settle_s=None),
            behavior=Lazy()).metrics  # fmt: skip
    assert m["success"] is False
    assert (
        m["judge"].startswith("stood still") or m["judge"] == "stopped with no marker truly in view"
    )
    assert math.isfinite(m["sim_time_s"])
