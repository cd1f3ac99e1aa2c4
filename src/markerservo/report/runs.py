"""Reading a finished run directory back: a short summary for the end of a CLI run."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from rich.markup import escape

from markerservo.errors import MarkerServoError
from markerservo.report.recorder import METRICS


def load_metrics(run_dir: str | Path) -> dict[str, Any]:
    """``metrics.json`` of a run directory as a dict."""
    path = Path(run_dir) / METRICS
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise MarkerServoError(
            f"{path} not found: is {run_dir} a run directory written by `markerservo sim`?"
        ) from exc
    except (OSError, ValueError) as exc:
        raise MarkerServoError(f"cannot read {path}: {exc}") from exc
    if not isinstance(data, dict):
        raise MarkerServoError(f"{path} does not hold a JSON object")
    return data


def _num(value: Any, fmt: str, unit: str = "") -> str:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return "—"
    return f"{value:{fmt}}{unit}"


def summarize(run_dir: str | Path) -> str:
    """A few lines of rich markup: outcome, time to goal, final errors, the files written."""
    run = Path(run_dir)
    m = load_metrics(run)
    ok = bool(m.get("success"))
    if m.get("interrupted"):
        verdict = "[yellow]INTERRUPTED[/]"
    else:
        verdict = "[bold green]SUCCESS[/]" if ok else "[bold red]FAILED[/]"
    head = f"{m.get('behavior', '?')} · {m.get('scene', '?')} · seed {m.get('seed', '?')}"
    lines = [
        f"{verdict}  {escape(head)}  [dim]{escape(str(m.get('reason', '')))}[/]",
        "  time to goal {}   sim {}   wall {}   detection {}   steps {}".format(
            _num(m.get("time_to_goal_s"), ".2f", " s"),
            _num(m.get("sim_time_s"), ".2f", " s"),
            _num(m.get("wall_time_s"), ".2f", " s"),
            _num(m.get("detection_rate"), ".0%"),
            m.get("frames", "—"),
        ),
        "  final e_d {}   final e_θ {}".format(
            _num(m.get("final_distance_error_m"), "+.3f", " m"),
            _num(m.get("final_heading_error_deg"), "+.1f", "°"),
        ),
    ]
    extra = [
        ("position error", "final_position_error_m", ".3f", " m"),
        ("planned", "planned_path_length_m", ".2f", " m"),
        ("driven", "driven_path_length_m", ".2f", " m"),
        ("collisions", "collisions", "d", ""),
    ]
    parts = [f"{label} {_num(m[key], fmt, unit)}" for label, key, fmt, unit in extra if key in m]
    if parts:
        lines.append("  " + "   ".join(parts))
    files = [f for f in m.get("files", []) if isinstance(f, str) and (run / f).exists()]
    if files:
        lines.append(f"  [dim]{escape(str(run))}/[/] " + "  ".join(escape(f) for f in files))
    for name, err in (m.get("report_errors") or {}).items():
        lines.append(f"  [red]could not write {escape(str(name))}: {escape(str(err))}[/]")
    return "\n".join(lines)
