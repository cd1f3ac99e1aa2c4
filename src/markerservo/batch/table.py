"""The results of a sweep: one row per run (``runs.csv``, ``runs.json``) and a summary
(``summary.json``): success rates with a Wilson interval and the spread of the true
errors, overall and per value of each swept parameter.

Units are in the column names as in ``timeseries.csv`` (``sim_time_s``,
``true_final_distance_error_m``, ``param_k_lin_per_s``); an empty cell is a missing value;
floats are written with ``repr`` so that reading them back gives the same numbers. The
``wall_*`` columns are the only ones that depend on the machine (how long a run took):
everything else is determined by the run's seed and parameters.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

from markerservo.batch.plan import Axis, RunSpec, SweepSpec

RUNS_CSV, RUNS_JSON, SUMMARY_JSON = "runs.csv", "runs.json", "summary.json"
WALL_PREFIX = "wall_"
PARAM_PREFIX = "param_"
# the ground-truth errors a summary reports, whichever of them the behaviour's judge has
ERROR_COLUMNS = (
    "true_final_distance_error_m", "true_final_heading_error_deg", "true_final_bearing_deg",
    "true_release_distance_m", "final_position_error_m", "final_heading_error_deg",
)  # fmt: skip
STAT_COLUMNS = (*ERROR_COLUMNS, "time_to_goal_s", "sim_time_s")
LABELS = {
    "true_final_distance_error_m": "true distance error (m)",
    "true_final_heading_error_deg": "true heading error (deg)",
    "true_final_bearing_deg": "true bearing to the marker (deg)",
    "true_release_distance_m": "box to the Thymio (m)",
    "final_position_error_m": "true position error (m)",
    "final_heading_error_deg": "true heading error (deg)",
    "time_to_goal_s": "time to goal (s)",
    "sim_time_s": "simulated time (s)",
}
_LEAD = ("index", "behaviour", "scene", "seed", "profile")
_OUTCOME = ("success", "behaviour_success", "state", "reason", "judge", "error")
# metrics that are no cell: the behaviour (a column already), the files of a run directory
_SKIP = frozenset({"behavior", "real_time_factor", "files", "sensing", "interrupted"})
_UNITS = {"m": "m", "s": "s", "m/s": "mps", "rad/s": "radps", "rad": "rad", "1/s": "per_s",
          "deg": "deg", "px": "px", "Hz": "hz", "m/s^2": "mps2", "rad/s^2": "radps2"}  # fmt: skip
Z95 = 1.959963984540054


def param_column(name: str, unit: str) -> str:
    """'k_lin', '1/s' -> 'param_k_lin_per_s' (the unit as ``timeseries.csv`` writes it)."""
    u = _UNITS.get(unit, "".join(c if c.isalnum() else "_" for c in unit).strip("_"))
    named = not u or name.endswith(f"_{u}")  # search_look_s is in seconds already
    return f"{PARAM_PREFIX}{name}" + ("" if named else f"_{u}")


def axis_column(axis: Axis) -> str:
    return param_column(axis.name, axis.unit)


def _units(behaviour: str) -> dict[str, str]:
    from markerservo.batch.plan import params_type
    from markerservo.behaviors.base import param_specs

    return {n: s.check.unit.split(",")[0].strip()
            for n, s in param_specs(params_type(behaviour)).items()}  # fmt: skip


def _sensing(sensing: Mapping[str, Any]) -> dict[str, Any]:
    """The drawn sensing figures flattened: ``sensing_front_latency_s``, lists by index."""
    out: dict[str, Any] = {}

    def put(key: str, v: Any) -> None:
        if isinstance(v, Mapping):
            for k, w in v.items():
                put(f"{key}_{k}", w)
        elif isinstance(v, list | tuple):
            for i, w in enumerate(v):
                put(f"{key}_{i}", w)
        elif isinstance(v, bool | int | float | str) or v is None:
            out[key] = v

    for k, v in sensing.items():
        if k != "profile":
            put(f"sensing_{k}", v)
    return out


def row_of(run: RunSpec, metrics: Mapping[str, Any], wall_s: float,
           error: str = "") -> dict[str, Any]:  # fmt: skip
    """One table row from a run's metrics (``runner.run``'s, or none when it raised)."""
    units = _units(run.behaviour)
    got = metrics.get("sensing")
    sensing: Mapping[str, Any] = got if isinstance(got, Mapping) else {}
    row: dict[str, Any] = {
        "index": run.index, "behaviour": run.behaviour, "scene": run.scene, "seed": run.seed,
        "profile": sensing.get("profile", run.profile or ""),
    }  # fmt: skip
    for name, value in run.params.items():
        row[param_column(name, units.get(name, ""))] = value
    row.update(success=bool(metrics.get("success", False)),
               behaviour_success=metrics.get("behaviour_success"), state=metrics.get("state"),
               reason=metrics.get("reason", error), judge=metrics.get("judge", ""),
               error=error)  # fmt: skip
    for k in sorted(metrics):
        v = metrics[k]
        if k not in _SKIP and k not in row and (isinstance(v, bool | int | float | str)
                                                 or v is None):  # fmt: skip
            row[k] = v
    row.update(_sensing(sensing))
    if run.out_dir is not None:
        row["run_dir"] = run.out_dir
    row[f"{WALL_PREFIX}time_s"] = wall_s
    rtf = metrics.get("real_time_factor")
    row[f"{WALL_PREFIX}real_time_factor"] = rtf if isinstance(rtf, float) else None
    return row


def columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Every column in a stable order: who ran, the swept parameters, the outcome, the
    other metrics, the sensing drawn, then the wall-clock columns."""
    seen: dict[str, None] = {}
    for r in rows:
        seen.update(dict.fromkeys(r))
    names = list(seen)
    params = [c for c in names if c.startswith(PARAM_PREFIX)]
    wall = [c for c in names if c.startswith(WALL_PREFIX)]
    sensing = sorted(c for c in names if c.startswith("sensing_"))
    head = [c for c in (*_LEAD, *params, *_OUTCOME) if c in seen]
    rest = sorted(set(names) - set(head) - set(sensing) - set(wall))
    errors = [c for c in ERROR_COLUMNS if c in rest]
    rest = [c for c in rest if c not in errors]
    return [*head, *errors, *rest, *sensing, *wall]


def deterministic(row: Mapping[str, Any]) -> dict[str, Any]:
    """A row without its wall-clock columns: what the seeds decide."""
    return {k: v for k, v in row.items() if not k.startswith(WALL_PREFIX)}


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, tuple | list):
        return ",".join(_cell(x) for x in v)
    return str(v)


def csv_text(rows: Sequence[Mapping[str, Any]]) -> str:
    cols = columns(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in cols])
    return buf.getvalue()


def _json_value(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None  # JSON has no NaN: a missing value, as an empty CSV cell
    if isinstance(v, tuple | list):
        return [_json_value(x) for x in v]
    if isinstance(v, Mapping):
        return {k: _json_value(x) for k, x in v.items()}
    return v


# ---------------------------------------------------------------------------- summary


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a success rate (95 % by default)."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def _finite(v: Any) -> TypeGuard[float]:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def spread(values: Sequence[Any]) -> dict[str, float | int]:
    """Median and 90th percentile of the absolute values (missing values left out)."""
    a = np.abs(np.asarray([float(v) for v in values if _finite(v)], dtype=np.float64))
    if a.size == 0:
        return {"n": 0, "median": math.nan, "p90": math.nan}
    return {"n": int(a.size), "median": float(np.median(a)), "p90": float(np.percentile(a, 90))}


def stat_columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The error columns (and the time to goal, the sim time) that have a value in some
    row."""
    return [c for c in STAT_COLUMNS if any(_finite(r.get(c)) for r in rows)]


def group_stats(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    n = len(rows)
    k = sum(bool(r.get("success")) for r in rows)
    lo, hi = wilson(k, n)
    out: dict[str, Any] = {
        "runs": n, "successes": k, "success_rate": k / n if n else math.nan,
        "wilson_95": [lo, hi], "errors": sum(bool(r.get("error")) for r in rows),
    }  # fmt: skip
    out.update({c: spread([r.get(c) for r in rows]) for c in stat_columns(rows)})
    return out


@dataclass(frozen=True)
class Group:
    """A value of a swept parameter (or a bin of a drawn range) and its rows' indices."""

    label: str
    value: Any  # the value, or the bin's centre
    rows: tuple[int, ...]


def swept(spec: SweepSpec) -> list[tuple[str, str]]:
    """(name, column) of everything a sweep varies besides the seed."""
    out = [("scene", "scene")] if len(spec.scenes) > 1 else []
    return out + [(a.name, axis_column(a)) for a in spec.axes]


def groups(spec: SweepSpec, name: str, rows: Sequence[Mapping[str, Any]],
           bins: int = 4) -> list[Group]:  # fmt: skip
    """The rows by value of ``name``: each listed value in the order given; a drawn range
    in ``bins`` quantile bins."""
    col = dict(swept(spec))[name]
    axis = next((a for a in spec.axes if a.name == name), None)
    if axis is None or not axis.is_range:
        values: Sequence[Any] = spec.scenes if axis is None else axis.values
        return [Group(_label(v), v, tuple(i for i, r in enumerate(rows) if r.get(col) == v))
                for v in values]  # fmt: skip
    v = np.asarray([float(r[col]) for r in rows], dtype=np.float64)
    if v.size == 0:
        return []
    edges = np.unique(np.quantile(v, np.linspace(0, 1, bins + 1)))
    if edges.size < 2:
        return [Group(_label(float(v[0])), float(v[0]), tuple(range(len(rows))))]
    idx = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, edges.size - 2)
    return [Group(f"{edges[b]:.4g}-{edges[b + 1]:.4g}", float((edges[b] + edges[b + 1]) / 2),
                  tuple(int(i) for i in np.flatnonzero(idx == b)))
            for b in range(edges.size - 1) if (idx == b).any()]  # fmt: skip


def _label(v: Any) -> str:
    if isinstance(v, tuple):
        return ",".join(_label(x) for x in v)
    if isinstance(v, float):
        return f"{v:g}"
    return str(v).lower() if isinstance(v, bool) else str(v)


def summarise(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], planned: int) -> dict[str, Any]:
    """``summary.json``: overall and per swept value (error spreads over every run with a
    value, successes or not: a gain that fails far off shows as a large p90)."""
    by_param = {}
    for name, _col in swept(spec):
        by_param[name] = [{"value": _json_value(g.value), "label": g.label,
                           **group_stats([rows[i] for i in g.rows])}
                          for g in groups(spec, name, rows)]  # fmt: skip
    wall = [float(w) for r in rows if _finite(w := r.get(f"{WALL_PREFIX}time_s"))]
    wall_s: dict[str, Any] = {**spread(wall), "total": sum(wall)}
    return _json_value({
        "complete": len(rows) == planned, "planned": planned, **group_stats(rows),
        "by_param": by_param, "wall_run_time_s": wall_s,
    })  # fmt: skip


# ---------------------------------------------------------------------------- files


def _write(path: Path, text: str) -> None:
    """Whole or not at all: a reader never sees half a table."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_results(out: Path, spec: SweepSpec, rows: Sequence[Mapping[str, Any]], planned: int,
                  extra: Mapping[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
    """``runs.csv``, ``runs.json`` (rows, columns, the spec, complete or not) and
    ``summary.json`` in ``out``; returns the summary. Rows sorted by run index."""
    out.mkdir(parents=True, exist_ok=True)
    rows = sorted(rows, key=lambda r: int(r["index"]))
    summary = summarise(spec, rows, planned)
    meta = {"complete": summary["complete"], "planned": planned, "finished": len(rows),
            "spec": spec.to_dict(), **(extra or {})}  # fmt: skip
    _write(out / RUNS_CSV, csv_text(rows))
    _write(out / RUNS_JSON, json.dumps(_json_value(
        {**meta, "columns": columns(rows), "rows": list(rows)}), indent=1) + "\n")  # fmt: skip
    _write(out / SUMMARY_JSON, json.dumps({**meta, **summary}, indent=1) + "\n")
    return summary


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))
