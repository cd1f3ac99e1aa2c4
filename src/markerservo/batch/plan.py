"""What a sweep runs: the grid (or a seeded random sample) of scenes, behaviour parameters
and seeds, expanded to one ``RunSpec`` per run, every value checked before anything runs.

Pure: no simulator, no I/O. Values are checked with the behaviours' own parameter checks
(``behaviors.base.coerce_value``), so ``--param`` refuses what ``sim -p`` refuses, in the
same words.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from markerservo.errors import MarkerServoError, ParameterError

MAX_RUNS = 1_000_000  # a plan is a list in memory: a typo like 0:10**9 is refused, not run
_RANGE = re.compile(r"\s*([^:,\[\]()]+):([^:,\[\]()]+)(?::([^:,\[\]()]+))?\s*")


@dataclass(frozen=True)
class Axis:
    """One swept behaviour parameter: a list of ``values`` (a grid axis), or a range
    ``low``..``high`` drawn uniformly per run (``--sample`` only). ``kind`` and ``unit``
    are the parameter's (``param_specs``)."""

    name: str
    kind: str
    unit: str = ""
    values: tuple[Any, ...] = ()
    low: float | None = None
    high: float | None = None

    @property
    def is_range(self) -> bool:
        return self.low is not None


@dataclass(frozen=True)
class SweepSpec:
    """A sweep as the user asked for it (``runs.json`` keeps it beside the rows)."""

    behaviour: str
    scenes: tuple[str, ...]
    seeds: tuple[int, ...]
    axes: tuple[Axis, ...] = ()
    sample: int | None = None  # None: the whole grid
    random_seed: int = 0
    duration: float = 60.0
    profile: str | None = None  # None: the runner's default (realistic for built-in scenes)
    settle_s: float | None = 2.0
    figures: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {
            "behaviour": self.behaviour, "scenes": list(self.scenes),
            "seeds": compact_seeds(self.seeds),
            "params": {a.name: ({"low": a.low, "high": a.high} if a.is_range
                                else [_plain(v) for v in a.values]) for a in self.axes},
            "sample": self.sample, "random_seed": self.random_seed,
            "duration_s": self.duration, "profile": self.profile, "settle_s": self.settle_s,
            "figures": self.figures,
        }  # fmt: skip


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep; ``index`` is its row in the table (plan order)."""

    index: int
    behaviour: str
    scene: str
    seed: int
    params: Mapping[str, Any] = field(default_factory=dict)
    duration: float = 60.0
    profile: str | None = None
    settle_s: float | None = 2.0
    out_dir: str | None = None  # a run directory with figures and video (``--figures``)


def _plain(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v


def behaviour_name(name: str) -> str:
    """The registry's name for what a user typed ('search_and_stop' -> 'search-and-stop')."""
    from markerservo.behaviors import BEHAVIORS

    key = name.strip().lower().replace("_", "-")
    if key not in BEHAVIORS:
        raise MarkerServoError(
            f"unknown behaviour {name!r}; choose one of {', '.join(sorted(BEHAVIORS))}"
        )
    return key


def params_type(behaviour: str) -> type:
    from markerservo.behaviors import BEHAVIORS

    cls: type = BEHAVIORS[behaviour_name(behaviour)].params_type  # type: ignore[attr-defined]
    return cls


# ---------------------------------------------------------------------------- seeds


def parse_seeds(text: str) -> tuple[int, ...]:
    """'0:200' (0 to 199), '7', '1,5,9' or a mix ('0:10,20:30'); each seed once."""
    out: list[int] = []
    how = "give seeds as START:STOP (STOP excluded), a number or a list, e.g. --seeds 0:200"
    for part in text.split(","):
        part = part.strip()
        try:
            if ":" in part:
                a, _, b = part.partition(":")
                lo, hi = int(a), int(b)
                if hi <= lo:
                    raise MarkerServoError(f"--seeds {text}: {part} is empty (STOP must be "
                                           f"greater than START); {how}")  # fmt: skip
                if hi - lo > MAX_RUNS:
                    raise MarkerServoError(f"--seeds {text}: more than {MAX_RUNS} seeds; {how}")
                out.extend(range(lo, hi))
            else:
                out.append(int(part))
        except ValueError:
            raise MarkerServoError(f"--seeds {text}: {part!r} is not a seed; {how}") from None
    if any(s < 0 for s in out):
        raise MarkerServoError(f"--seeds {text}: seeds are >= 0; {how}")
    if len(set(out)) != len(out):
        raise MarkerServoError(f"--seeds {text}: a seed is given twice; give each once")
    return tuple(out)


def compact_seeds(seeds: Sequence[int]) -> str:
    """The seeds as ``parse_seeds`` reads them, runs of consecutive seeds as START:STOP."""
    parts: list[str] = []
    i = 0
    while i < len(seeds):
        j = i
        while j + 1 < len(seeds) and seeds[j + 1] == seeds[j] + 1:
            j += 1
        parts.append(f"{seeds[i]}:{seeds[j] + 1}" if j > i else str(seeds[i]))
        i = j + 1
    return ",".join(parts)


# ---------------------------------------------------------------------------- parameters


def _split_values(text: str) -> list[str]:
    """Split at the commas outside brackets: '[1,2],[3]' -> ['[1,2]', '[3]']."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        depth += 1 if ch in "[(" else -1 if ch in "])" else 0
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    return [p.strip() for p in parts]


def _coerce(behaviour: str, cls: type, name: str, text: str, typed: str) -> Any:
    """``text`` as parameter ``name``'s value, or one line naming what the user typed."""
    from markerservo.behaviors.base import coerce_value, param_specs, type_name

    try:
        return coerce_value(behaviour, cls, name, text)
    except ParameterError as exc:
        kind = type_name(param_specs(cls)[name])
        eg = f", e.g. --param {name}={exc.example}" if exc.example else ""
        raise ParameterError(
            f"--param {typed}: {text!r} is no {kind} value: {name} {exc.need}{eg}",
            name, exc.need, exc.example,
        ) from None  # fmt: skip


def _range_axis(behaviour: str, cls: type, name: str, m: re.Match[str], typed: str,
                kind: str, unit: str) -> Axis:  # fmt: skip
    lo = _coerce(behaviour, cls, name, m.group(1), typed)
    hi = _coerce(behaviour, cls, name, m.group(2), typed)
    if not hi > lo:
        raise ParameterError(f"--param {typed}: a range LOW:HIGH needs HIGH > LOW", name)
    if m.group(3) is None:
        return Axis(name, kind, unit, low=float(lo), high=float(hi))
    try:
        n = int(m.group(3))
    except ValueError:
        n = 0
    if n < 2:
        raise ParameterError(
            f"--param {typed}: LOW:HIGH:COUNT needs a COUNT of 2 or more, e.g. "
            f"--param {name}={m.group(1)}:{m.group(2)}:5", name,
        )  # fmt: skip
    grid = np.linspace(float(lo), float(hi), n)
    # 12 digits: 0.2:0.5:4 gives 0.3, not linspace's 0.30000000000000004
    values = tuple(round(float(v)) if kind == "int" else float(f"{v:.12g}") for v in grid)
    if len(set(values)) != len(values):
        raise ParameterError(f"--param {typed}: {n} integers do not fit between "
                             f"{lo} and {hi}; use a smaller COUNT", name)  # fmt: skip
    return Axis(name, kind, unit, values=tuple(_coerce(behaviour, cls, name, str(v), typed)
                                               for v in values))  # fmt: skip


def parse_axis(behaviour: str, text: str) -> Axis:
    """One ``--param``: ``NAME=V1,V2,...`` (a list), ``NAME=LOW:HIGH:COUNT`` (evenly
    spaced) or ``NAME=LOW:HIGH`` (drawn per run; with ``--sample``). A tuple-valued
    parameter's values are bracketed: ``box_ids=[55,56],[57]``."""
    from markerservo.behaviors.base import param_specs

    behaviour = behaviour_name(behaviour)
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or not name or not values.strip():
        raise ParameterError(
            f"--param takes NAME=VALUES, got {text!r}; e.g. --param k_lin=0.3,0.5,1.0"
        )
    cls = params_type(behaviour)
    specs = param_specs(cls)
    if name not in specs:
        from markerservo.cli.params import unknown_parameter_hint

        raise ParameterError(f"--param {text}: behaviour {behaviour!r} has no parameter "
                             f"{name!r}; {unknown_parameter_hint(behaviour, name)}")  # fmt: skip
    spec = specs[name]
    unit = spec.check.unit.split(",")[0].strip()
    m = _RANGE.fullmatch(values)
    if m is not None and spec.length is None and spec.kind in ("int", "float"):
        return _range_axis(behaviour, cls, name, m, text, spec.kind, unit)
    bracketed = any(c in values for c in "[(")
    items = _split_values(values) if bracketed or spec.length is None else [values.strip()]
    out = tuple(_coerce(behaviour, cls, name, v, text) for v in items)
    if len(set(map(repr, out))) != len(out):
        raise ParameterError(f"--param {text}: a value is given twice; give each once", name)
    return Axis(name, spec.kind, unit, values=out)


def parse_axes(behaviour: str, items: Sequence[str]) -> tuple[Axis, ...]:
    axes = tuple(parse_axis(behaviour, t) for t in items)
    names = [a.name for a in axes]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ParameterError(f"--param {twice[0]} is given twice; give its values in one "
                             f"--param, e.g. --param {twice[0]}=A,B,C", twice[0])  # fmt: skip
    return axes


# ---------------------------------------------------------------------------- expansion


def grid_size(spec: SweepSpec) -> int:
    """The runs of the discrete grid: scenes x listed values x seeds."""
    n = len(spec.scenes) * len(spec.seeds)
    return n * math.prod(len(a.values) for a in spec.axes if not a.is_range)


def _draw(axis: Axis, rng: np.random.Generator) -> Any:
    assert axis.low is not None and axis.high is not None
    if axis.kind == "int":
        return int(rng.integers(int(axis.low), int(axis.high) + 1))
    return float(rng.uniform(axis.low, axis.high))


def expand(spec: SweepSpec) -> list[RunSpec]:
    """Every run of the sweep, in plan order: the grid (scene, then each ``--param`` in the
    order given, then seed innermost), or ``sample`` runs of it drawn with
    ``random_seed`` (distinct grid points; a range axis drawn uniformly per run)."""
    discrete = [a for a in spec.axes if not a.is_range]
    ranges = [a for a in spec.axes if a.is_range]
    size = grid_size(spec)
    if ranges and spec.sample is None:
        raise MarkerServoError(
            f"--param {ranges[0].name}={ranges[0].low:g}:{ranges[0].high:g} is a range to "
            f"draw from: add --sample N (N runs), or give a count to run evenly spaced "
            f"values, e.g. --param {ranges[0].name}={ranges[0].low:g}:{ranges[0].high:g}:5"
        )
    if spec.sample is not None and spec.sample < 1:
        raise MarkerServoError(f"--sample {spec.sample}: give 1 run or more")
    if spec.sample is not None and spec.sample > size and not ranges:
        raise MarkerServoError(f"--sample {spec.sample} is more than the grid's {size} runs "
                               "(each would repeat exactly); drop --sample to run them all")  # fmt: skip
    n = size if spec.sample is None else spec.sample
    if n > MAX_RUNS:
        raise MarkerServoError(f"the sweep has {n} runs, more than {MAX_RUNS}; "
                               "use --sample N or fewer seeds or values")  # fmt: skip
    shape = [len(spec.scenes), *(len(a.values) for a in discrete), len(spec.seeds)]
    rng = np.random.default_rng(spec.random_seed)
    if spec.sample is None:
        points: Sequence[int] = range(size)
    else:
        points = [int(i) for i in rng.choice(size, n, replace=n > size)]
    runs = []
    for index, flat in enumerate(points):
        at = np.unravel_index(flat, shape)
        params = {a.name: a.values[int(k)] for a, k in zip(discrete, at[1:-1], strict=True)}
        params.update({a.name: _draw(a, rng) for a in ranges})
        # in the order the user gave them (the table's columns follow it)
        params = {a.name: params[a.name] for a in spec.axes}
        scene = spec.scenes[int(at[0])]
        out_dir = f"runs/{index:04d}" if spec.figures else None
        runs.append(RunSpec(index, spec.behaviour, scene, spec.seeds[int(at[-1])], params,
                            spec.duration, spec.profile, spec.settle_s, out_dir))  # fmt: skip
    return runs


def check_combinations(runs: Sequence[RunSpec]) -> None:
    """Build the behaviour once per distinct parameter set: a check across parameters
    (a stop band inside its resume band, ...) refuses the sweep before any run starts."""
    from markerservo.behaviors import make_behavior

    seen: set[tuple[tuple[str, str], ...]] = set()
    for r in runs:
        key = tuple((k, repr(v)) for k, v in r.params.items())
        if key in seen:
            continue
        seen.add(key)
        try:
            make_behavior(r.behaviour, **dict(r.params))
        except ParameterError as exc:
            given = ", ".join(f"{k}={v!r}" for k, v in r.params.items())
            raise ParameterError(f"run {r.index} ({given}): {exc}", exc.name) from None


def all_runs(spec: SweepSpec) -> list[RunSpec]:
    """``expand`` and ``check_combinations``: the runs, every one of them valid."""
    runs = expand(spec)
    check_combinations(runs)
    return runs
