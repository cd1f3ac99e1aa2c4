"""Bad ``-p NAME=VALUE`` behaviour parameters through ``markerservo sim`` (issue 13).

Every behaviour's parameter dataclass is introspected, so a new parameter is fuzzed without
touching this file. Per field, seeded draws from each group: text of the wrong type (lists,
empty, unicode, escapes), NaN and the infinities, 0, negatives and huge numbers (1e308,
10**400), and for its kind booleans spelled many ways or tuples of the wrong length or
element type; plus malformed ``-p`` items (``k=``, ``=v``, no
``=``), unknown names, a parameter given twice, and a few valid values (those run 0.3 s of
simulation). Each case writes to a fresh ``--out`` directory under ``root/out``; a case
that is rejected (exit 1) must leave it absent or empty, which the harness does not check:
``tests/behaviors/test_base_validation.py`` runs a sample through the CLI and does.
"""

from __future__ import annotations

import dataclasses
import random
import typing
from pathlib import Path
from typing import Any

from tests.fuzz.harness import Case

BEHAVIOURS = ("chase", "search-and-stop", "pick-and-follow", "overhead-nav")

# Per field, one value from each group (and one more from its kind's pool): with ~100
# parameters a full cross product would be ~1,500 cases (7 minutes); each seed draws others.
TEXT = ["fast", "", "[1, 2]", "{}", "é", "été", "\u202e0.3", "1\\n2", "\\x00", "\t", "'0.3'",
        "0,3", "0x10", "1_000", "()", "-", ".", "e", "1e", "--1", "٣", "0.3 m", "\x1b[2J"]  # fmt: skip
NONFINITE = ["nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e309", "-1e309"]
EXTREME = ["0", "-0", "-1", "-0.001", "1e308", "-1e308", "1" + "0" * 400, "-" + "1" * 400,
           "1e-320", "4294967296"]  # fmt: skip
BOOLS = ["true", "false", "True", "FALSE", "yes", "no", "on", "off", "1", "0", "y", "n",
         "t", "f", "2", "-1", "truee", "ja"]  # fmt: skip
TUPLES = ["1,2", "1,2,3", "1,2,3,4", "1,2,3,4,5", "1", "a,b,c", "1,nan,3", "1,inf,3,4",
          "(1,2,3)", "[1,2,3]", "1;2;3;4", "1,,2", ",", "1e308,1e308,1e308,1e308",
          "-1,-1,1,1", "1,-1,-1,1", "0,0,0", "0.1,0.05,0.2", "55,56", "1.5,2.5",
          "true,false", "1,2,3,4,5,6,7,8", "[1,2", "1 2 3"]  # fmt: skip
NUMBERS = ["2.5", "7", "65535", "0.3", "+1", ".5", "5.", "1E2", "none", "null", "true"]


def _param_types() -> dict[str, type[Any]]:
    from markerservo.behaviors import make_behavior

    return {name: type(make_behavior(name).params) for name in BEHAVIOURS}


def _kind(hint: Any) -> str:
    """'tuple', 'bool', 'int', 'float' or 'str' for a field's type hint."""
    args = [a for a in typing.get_args(hint) if a is not type(None)] or [hint]
    if any(typing.get_origin(a) is tuple for a in args):
        return "tuple"
    for kind in (bool, int, float, str):
        if kind in args:
            return kind.__name__
    return "str"


def _valid(value: Any) -> str:
    """A field's default written as a ``-p`` value."""
    if value is None:
        return "none"
    if isinstance(value, tuple):
        return ",".join(str(v) for v in value)
    return str(value).lower() if isinstance(value, bool) else str(value)


def _pool(kind: str) -> list[str]:
    """Values aimed at a field of ``kind``: wrong spellings, lengths and element types."""
    if kind == "tuple":
        return TUPLES
    if kind == "bool":
        return BOOLS
    return NUMBERS + TUPLES[:4] + BOOLS[:4]


def generate(root: Path, seed: int) -> list[Case]:
    rng = random.Random(seed)
    root.mkdir(parents=True, exist_ok=True)
    cases: list[Case] = []

    def case(behaviour: str, kind: str, items: list[str]) -> None:
        name = f"params/{behaviour}-{kind}-{len(cases)}"
        out = root / "out" / name.replace("/", "_")
        argv = ["sim", behaviour, "--duration", "0.3", "--no-video", "--ideal", "--out", str(out)]
        for item in items:
            argv += ["-p", item]
        cases.append(Case(name, tuple(argv)))

    for behaviour, cls in _param_types().items():
        hints = typing.get_type_hints(cls)
        defaults = cls()
        fields = [f.name for f in dataclasses.fields(cls)]
        for key in fields:
            pool = _pool(_kind(hints[key]))
            values = [rng.choice(g) for g in (TEXT, NONFINITE, EXTREME, pool)]
            values.append(rng.choice([v for v in TEXT + NONFINITE + EXTREME + pool
                                      if v not in values]))  # fmt: skip
            for value in values:
                case(behaviour, key, [f"{key}={value}"])
        # malformed items, unknown names, duplicates, and several at once
        key = rng.choice(fields)
        for item in [f"{key}=", f"={_valid(getattr(defaults, key))}", key, "=", "", " = ",
                     f"{key}==1", f" {key} =1", f"{key.upper()}=1", "no_such_param=1",
                     f"{key}_=1", "é=1", "k\\n=1", f"{key}.x=1"]:  # fmt: skip
            case(behaviour, "form", [item])
        dup = rng.choice(fields)
        value = _valid(getattr(defaults, dup))
        case(behaviour, "twice", [f"{dup}={value}", f"{dup}={value}"])
        case(behaviour, "twice", [f"{dup}={value}", f"{dup}=fast"])
        case(behaviour, "twice", [f"{dup}=nan", f"{dup}={value}"])
        mixed = rng.sample(fields, min(3, len(fields)))
        case(behaviour, "several", [f"{mixed[0]}={_valid(getattr(defaults, mixed[0]))}",
                                    f"{mixed[1]}=inf", f"{mixed[2]}=fast"])  # fmt: skip
        # a few valid values, which run: the defaults spelled out, and one at a time
        case(behaviour, "valid", [f"{k}={_valid(getattr(defaults, k))}" for k in fields])
        for k in rng.sample(fields, 2):
            case(behaviour, "valid", [f"{k}={_valid(getattr(defaults, k))}"])
    return cases
