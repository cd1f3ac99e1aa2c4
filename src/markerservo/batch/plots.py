"""A sweep's figures: per swept parameter, the success rate with its 95 % Wilson interval
(``success_vs_NAME.png``) and each true error of every run with the median and 90th
percentile per value (``error_vs_NAME.png``). Matplotlib's object API on an Agg canvas:
no display, no global state."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from markerservo.batch.plan import SweepSpec
from markerservo.batch.table import (
    ERROR_COLUMNS,
    LABELS,
    Group,
    groups,
    stat_columns,
    swept,
    wilson,
)


def _figure(ncols: int, nrows: int, size: tuple[float, float]) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=90, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    return fig, axes


def _numeric(gs: Sequence[Group]) -> bool:
    return all(isinstance(g.value, int | float) and not isinstance(g.value, bool) for g in gs)


def _xs(gs: Sequence[Group]) -> list[float]:
    """Where each value sits on the x axis: the number itself, else its position."""
    return [float(g.value) for g in gs] if _numeric(gs) else [float(i) for i in range(len(gs))]


def _x_axis(ax: Any, gs: Sequence[Group], label: str) -> None:
    if not _numeric(gs):
        ax.set_xticks(range(len(gs)), [g.label for g in gs], rotation=20 if len(gs) > 4 else 0)
    ax.set_xlabel(label)


def _label(spec: SweepSpec, name: str) -> str:
    axis = next((a for a in spec.axes if a.name == name), None)
    unit = axis.unit if axis is not None else ""
    drawn = " (drawn; quantile bins)" if axis is not None and axis.is_range else ""
    return (f"{name} ({unit})" if unit else name) + drawn


def success_plot(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], name: str,
                 out: Path) -> str:  # fmt: skip
    gs = [g for g in groups(spec, name, rows) if g.rows]
    fig, axes = _figure(1, 1, (6.4, 4.0))
    ax = axes[0, 0]
    xs = _xs(gs)
    rate, lo, hi = [], [], []
    for g in gs:
        k = sum(bool(rows[i].get("success")) for i in g.rows)
        a, b = wilson(k, len(g.rows))
        rate.append(k / len(g.rows))
        lo.append(rate[-1] - a)
        hi.append(b - rate[-1])
    ax.errorbar(xs, rate, yerr=[lo, hi], fmt="o-", capsize=4, color="C0",
                label="success rate (ground truth), 95 % Wilson interval")  # fmt: skip
    for x, r, g in zip(xs, rate, gs, strict=True):
        ax.annotate(f"n={len(g.rows)}", (x, r), textcoords="offset points", xytext=(5, 5),
                    fontsize=8)  # fmt: skip
    _x_axis(ax, gs, _label(spec, name))
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.05, 1.1)
    ax.legend(fontsize=8, loc="best")
    ax.margins(x=0.08)
    fig.suptitle(f"{spec.behaviour}: success against {name} ({len(rows)} runs)")
    file = f"success_vs_{_file(name)}.png"
    fig.savefig(out / file)
    return file


def error_plot(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], name: str,
               out: Path) -> str | None:  # fmt: skip
    """Every run's |error| per value (jittered), its median and 90th percentile; None when
    the behaviour's judge reports no error."""
    cols = [c for c in stat_columns(rows) if c in ERROR_COLUMNS][:2]
    if not cols:
        return None
    gs = [g for g in groups(spec, name, rows) if g.rows]
    fig, axes = _figure(len(cols), 1, (5.6 * len(cols), 4.0))
    xs = _xs(gs)
    step = float(np.min(np.diff(sorted(xs)))) if len(xs) > 1 else 1.0
    rng = np.random.default_rng(0)  # the jitter only: the same figure every time
    col_name = dict(swept(spec))[name]
    for ax, col in zip(axes[0], cols, strict=True):
        med, p90, at = [], [], []
        for x, g in zip(xs, gs, strict=True):
            v = np.abs([float(rows[i][col]) for i in g.rows if _ok(rows[i].get(col))])
            if v.size == 0:
                continue
            ok = np.asarray([bool(rows[i].get("success")) for i in g.rows
                             if _ok(rows[i].get(col))])  # fmt: skip
            if _numeric(gs) and any(a.is_range and a.name == name for a in spec.axes):
                px = np.asarray([float(rows[i][col_name]) for i in g.rows
                                 if _ok(rows[i].get(col))])  # fmt: skip
            else:
                px = x + rng.uniform(-0.08, 0.08, v.size) * step
            ax.scatter(px[ok], v[ok], s=10, color="C2", alpha=0.6)
            ax.scatter(px[~ok], v[~ok], s=14, color="C3", marker="x", alpha=0.8)
            med.append(float(np.median(v)))
            p90.append(float(np.percentile(v, 90)))
            at.append(x)
        ax.plot(at, med, "o-", color="k", label="median")
        ax.plot(at, p90, "s--", color="0.4", label="90th percentile")
        ax.scatter([], [], s=10, color="C2", label="a run: success")
        ax.scatter([], [], s=14, color="C3", marker="x", label="a run: no success")
        _x_axis(ax, gs, _label(spec, name))
        ax.set_ylabel(f"|{LABELS.get(col, col)}|")
        ax.legend(fontsize=8)
    fig.suptitle(f"{spec.behaviour}: final true errors against {name} ({len(rows)} runs)")
    file = f"error_vs_{_file(name)}.png"
    fig.savefig(out / file)
    return file


def _ok(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and bool(np.isfinite(v))


def _file(name: str) -> str:
    return "".join(c if c.isalnum() or c in "_-" else "_" for c in name)


def write_plots(spec: SweepSpec, rows: Sequence[Mapping[str, Any]], out: Path) -> list[str]:
    """Both figures per swept parameter into ``out``; the files written."""
    rows = sorted(rows, key=lambda r: int(r["index"]))
    files: list[str] = []
    if not rows:
        return files
    for name, _col in swept(spec):
        files.append(success_plot(spec, rows, name, out))
        err = error_plot(spec, rows, name, out)
        if err is not None:
            files.append(err)
    return files
