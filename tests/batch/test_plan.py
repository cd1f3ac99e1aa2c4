"""The sweep's plan: grids expand in a fixed order, samples are determined by their seed,
and every value is checked with the behaviours' own parameter checks."""

from __future__ import annotations

import pytest

from markerservo.batch.plan import (
    SweepSpec,
    all_runs,
    compact_seeds,
    expand,
    grid_size,
    parse_axes,
    parse_axis,
    parse_seeds,
)
from markerservo.errors import MarkerServoError, ParameterError


def test_seeds_ranges_lists_and_mixes() -> None:
    assert parse_seeds("0:5") == (0, 1, 2, 3, 4)
    assert parse_seeds("7") == (7,)
    assert parse_seeds("1, 5,9") == (1, 5, 9)
    assert parse_seeds("0:3,10:12") == (0, 1, 2, 10, 11)
    assert compact_seeds(parse_seeds("0:3,10:12,20")) == "0:3,10:12,20"


@pytest.mark.parametrize(
    ("text", "words"),
    [("5:2", "is empty"), ("a:3", "is not a seed"), ("-1", ">= 0"), ("1,1", "twice"),
     ("0:2000000", "more than"), ("", "is not a seed")],
)  # fmt: skip
def test_bad_seeds_say_what_and_how(text: str, words: str) -> None:
    with pytest.raises(MarkerServoError, match=words) as e:
        parse_seeds(text)
    assert "--seeds" in str(e.value) and "\n" not in str(e.value)


def test_grid_expands_scene_then_params_in_order_then_seed() -> None:
    axes = parse_axes("chase", ["k_lin=0.3,0.5,1.0", "d_desired=0.2,0.4"])
    spec = SweepSpec("chase", ("chase", "chase_moving"), (0, 1), axes, duration=8.0)
    runs = expand(spec)
    assert grid_size(spec) == len(runs) == 2 * 3 * 2 * 2
    assert [r.index for r in runs] == list(range(24))
    assert [(r.scene, r.params["k_lin"], r.params["d_desired"], r.seed) for r in runs[:5]] == [
        ("chase", 0.3, 0.2, 0), ("chase", 0.3, 0.2, 1), ("chase", 0.3, 0.4, 0),
        ("chase", 0.3, 0.4, 1), ("chase", 0.5, 0.2, 0),
    ]  # fmt: skip
    assert runs[-1].scene == "chase_moving" and runs[-1].params == {"k_lin": 1.0, "d_desired": 0.4}
    # every combination exactly once
    keys = {(r.scene, r.params["k_lin"], r.params["d_desired"], r.seed) for r in runs}
    assert len(keys) == 24
    assert all(r.duration == 8.0 and r.out_dir is None for r in runs)


def test_values_are_typed_evenly_spaced_and_tuples_bracketed() -> None:
    assert parse_axis("chase", "k_lin=0.5,1").values == (0.5, 1.0)
    assert parse_axis("chase", "d_desired=0.2:0.5:4").values == (0.2, 0.3, 0.4, 0.5)
    assert parse_axis("pick-and-follow", "box_id=55:57:3").values == (55, 56, 57)
    assert parse_axis("chase", "finish_on_goal=true,false").values == (True, False)
    assert parse_axis("chase", "target_id=none,0").values == (None, 0)
    assert parse_axis("pick-and-follow", "box_ids=[55,56],[57]").values == ((55, 56), (57,))
    # a tuple parameter without brackets is one value, as -p reads it
    assert parse_axis("pick-and-follow", "box_ids=55,56").values == ((55, 56),)
    a = parse_axis("chase", "k_ang=0.5:2")
    assert a.is_range and (a.low, a.high) == (0.5, 2.0) and a.unit == "1/s"


@pytest.mark.parametrize(
    ("text", "words"),
    [("k_lin=fast", "--param k_lin=fast: 'fast' is no float value: k_lin must be a number > 0"),
     ("k_lni=1", "has no parameter 'k_lni'; did you mean k_lin?"),
     ("k_lin", "--param takes NAME=VALUES"),
     ("k_lin=0.5,0.5", "given twice"),
     ("k_lin=1:0.5", "HIGH > LOW"),
     ("k_lin=0.1:1:1", "COUNT of 2 or more"),
     ("v_max=0.1,9", "'9' is no float value: v_max must be a number > 0 and <= 3.5")],
)  # fmt: skip
def test_bad_values_are_one_line_naming_the_parameter(text: str, words: str) -> None:
    with pytest.raises(ParameterError) as e:
        parse_axis("chase", text)
    assert words in str(e.value) and "\n" not in str(e.value)


def test_a_parameter_twice_and_an_unknown_behaviour_are_refused() -> None:
    with pytest.raises(ParameterError, match="k_lin is given twice"):
        parse_axes("chase", ["k_lin=0.5", "k_lin=1.0"])
    with pytest.raises(MarkerServoError, match="unknown behaviour 'chasee'"):
        parse_axis("chasee", "k_lin=1")


def test_a_check_across_parameters_refuses_the_sweep_before_it_runs() -> None:
    spec = SweepSpec("chase", ("chase",), (0,), parse_axes("chase", ["resume_distance=0.1,0.03"]))
    with pytest.raises(ParameterError, match=r"run 1 \(resume_distance=0.03\): chase: resume"):
        all_runs(spec)


def test_a_sample_is_determined_by_its_seed_and_has_distinct_points() -> None:
    axes = parse_axes("chase", ["k_lin=0.3,0.5,1.0"])
    spec = SweepSpec("chase", ("chase",), tuple(range(50)), axes, sample=20, random_seed=3)
    a, b = expand(spec), expand(spec)
    assert a == b and len(a) == 20
    assert len({(r.seed, r.params["k_lin"]) for r in a}) == 20  # no run twice
    other = expand(SweepSpec("chase", ("chase",), tuple(range(50)), axes, sample=20,
                             random_seed=4))  # fmt: skip
    assert [(r.seed, r.params["k_lin"]) for r in other] != [(r.seed, r.params["k_lin"]) for r in a]


def test_a_drawn_range_stays_in_its_bounds_and_repeats_with_its_seed() -> None:
    axes = parse_axes("chase", ["k_ang=0.5:2.0", "k_lin=0.5,1.0"])
    spec = SweepSpec("chase", ("chase",), (0, 1), axes, sample=30, random_seed=1)
    runs = expand(spec)
    ks = [r.params["k_ang"] for r in runs]
    assert len(runs) == 30 and all(0.5 <= k <= 2.0 for k in ks) and len(set(ks)) == 30
    assert list(runs[0].params) == ["k_ang", "k_lin"]  # the order given
    assert expand(spec) == runs


def test_sampling_mistakes_are_refused() -> None:
    axes = parse_axes("chase", ["k_lin=0.5,1.0"])
    with pytest.raises(MarkerServoError, match="more than the grid's 4 runs"):
        expand(SweepSpec("chase", ("chase",), (0, 1), axes, sample=5))
    with pytest.raises(MarkerServoError, match="add --sample N"):
        expand(SweepSpec("chase", ("chase",), (0,), parse_axes("chase", ["k_lin=0.5:1"])))


def test_figures_give_each_run_its_directory() -> None:
    runs = expand(SweepSpec("chase", ("chase",), (0, 1), figures=True))
    assert [r.out_dir for r in runs] == ["runs/0000", "runs/0001"]
