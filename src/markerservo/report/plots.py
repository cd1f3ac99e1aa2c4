"""The run's figures: errors over time (seed 000's required plot), commands, top view.

Each function takes plain data and returns a :class:`matplotlib.figure.Figure` built
without pyplot, so there is no global figure state and no GUI backend is ever touched
(``Figure.savefig`` renders with Agg).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Patch, Polygon

from markerservo.report.data import SceneGeometry, Series

DPI = 120
# Light, distinct backgrounds for the behaviour's states, in order of first appearance.
STATE_COLORS = (
    "#a6cee3",
    "#fdbf6f",
    "#b2df8a",
    "#cab2d6",
    "#fb9a99",
    "#ffff99",
    "#d9d9d9",
    "#80b1d3",
    "#fccde5",
    "#ccebc5",
)
LINE = "#1f4e9c"
LIMIT = "#c0392b"
BAND = "#2ca02c"


def state_palette(states: Sequence[str]) -> dict[str, str]:
    """A colour per state, stable for a given order of first appearance."""
    palette: dict[str, str] = {}
    for s in states:
        if s not in palette:
            palette[s] = STATE_COLORS[len(palette) % len(STATE_COLORS)]
    return palette


def _mark_state_changes(ax: Axes, series: Series) -> None:
    for _state, t0, _t1 in series.state_spans()[1:]:
        ax.axvline(t0, color="0.45", lw=0.7, ls=":", zorder=1)


def _state_ribbon(ax: Axes, series: Series, palette: Mapping[str, str]) -> list[str]:
    """The behaviour's states as a coloured timeline; returns the states left unlabelled."""
    spans = series.state_spans()
    total = (spans[-1][2] - spans[0][1]) if spans else 0.0
    labelled: set[str] = set()
    for state, t0, t1 in spans:
        ax.axvspan(t0, t1, color=palette[state], lw=0)
        if total > 0 and (t1 - t0) / total > 0.06:
            ax.text(
                (t0 + t1) / 2, 0.5, state, ha="center", va="center", fontsize="small", clip_on=True
            )
            labelled.add(state)
    ax.set_yticks([])
    ax.set_ylim(0, 1)
    ax.set_ylabel("state", rotation=0, ha="right", va="center")
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)
    return [s for s in palette if s not in labelled]


def _state_legend(fig: Figure, palette: Mapping[str, str], states: Sequence[str]) -> None:
    if not states:
        return
    handles = [Patch(facecolor=palette[s], label=s) for s in states]
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncols=min(len(handles), 6),
        frameon=False,
        fontsize="small",
    )


def _legend(ax: Axes) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize="small", frameon=False)


def _goal_line(axes: Sequence[Axes], time_to_goal: float | None) -> None:
    if time_to_goal is None:
        return
    for ax in axes:
        ax.axvline(time_to_goal, color="k", lw=1.2, ls="--", zorder=3, label="goal reached")


def _finish_time_axis(ax: Axes, series: Series) -> None:
    ax.set_xlabel("time (s)")
    if len(series.t):
        t0, t1 = float(series.t[0]), float(series.t[-1])
        ax.set_xlim(t0, t1 if t1 > t0 else t0 + 1.0)


def _no_data(ax: Axes, text: str) -> None:
    ax.text(
        0.5,
        0.5,
        text,
        transform=ax.transAxes,
        ha="center",
        va="center",
        color="0.3",
        zorder=10,
        bbox={"boxstyle": "round", "fc": "white", "ec": "0.7"},
    )


def _time_axes(fig: Figure, n: int, series: Series) -> tuple[Axes, list[Axes], list[str]]:
    """A state ribbon on top of ``n`` panels sharing the time axis."""
    axes = fig.subplots(n + 1, 1, sharex=True, height_ratios=[0.28] + [1.0] * n)
    ribbon, panels = axes[0], list(axes[1:])
    palette = state_palette(series.states)
    unlabelled = _state_ribbon(ribbon, series, palette)
    for ax in panels:
        _mark_state_changes(ax, series)
        ax.grid(True, alpha=0.35)
    _state_legend(fig, palette, unlabelled)
    return ribbon, panels, unlabelled


def _detection_strip(ribbon: Axes, series: Series) -> None:
    """Where a marker was seen: a dark bar under the states (seen / not seen)."""
    if len(series.t) < 1:
        return
    edges = np.append(series.t, series.t[-1])
    seen = series.detected
    start = None
    for i in range(len(seen) + 1):
        on = i < len(seen) and bool(seen[i])
        if on and start is None:
            start = i
        elif not on and start is not None:
            ribbon.axvspan(edges[start], edges[i], ymin=0.0, ymax=0.22, color="0.25", lw=0)
            start = None
    ribbon.set_yticks([0.11], ["marker seen"], fontsize="x-small")
    ribbon.tick_params(axis="y", length=0)


def errors_figure(
    series: Series,
    *,
    title: str,
    distance_tolerance_m: float | None = 0.05,
    heading_tolerance_rad: float | None = math.radians(10.0),
    time_to_goal_s: float | None = None,
) -> Figure:
    """Distance error e_d (seed 000 eq. 5) and heading error e_theta (eq. 4) over time.

    The stop thresholds (seed 000: 5 cm and 10 degrees) are drawn as bands around zero, the
    behaviour's states as a timeline on top; gaps in a line are steps without a marker.
    """
    fig = Figure(figsize=(10, 6.6), dpi=DPI, layout="constrained")
    ribbon, (ax_d, ax_h), _ = _time_axes(fig, 2, series)
    _detection_strip(ribbon, series)
    heading_deg = np.degrees(series.heading_error_rad)
    heading_tol = None if heading_tolerance_rad is None else math.degrees(heading_tolerance_rad)
    panels = (
        (ax_d, series.distance_error_m, "distance error $e_d$ (m)", distance_tolerance_m, "m"),
        (ax_h, heading_deg, "heading error $e_\\theta$ (deg)", heading_tol, "deg"),
    )
    for ax, values, label, tol, unit in panels:
        if tol is not None and tol > 0:
            tol_text = f"{tol * 100:g} cm" if unit == "m" else f"{tol:g}°"
            ax.axhspan(
                -tol, tol, color=BAND, alpha=0.15, lw=0, zorder=1, label=f"stop band ±{tol_text}"
            )
        ax.axhline(0.0, color="0.3", lw=0.8, zorder=1)
        if np.any(np.isfinite(values)):
            ax.plot(series.t, values, color=LINE, lw=1.8, zorder=4, label=label.split(" (")[0])
            # lone finite samples between gaps would be invisible as a line
            ax.plot(series.t, values, ".", color=LINE, ms=2.0, zorder=4)
        else:
            _no_data(
                ax,
                "no marker seen: no error to plot"
                if len(series.t)
                else "no control steps recorded",
            )
        ax.set_ylabel(label)
    _goal_line((ax_d, ax_h), time_to_goal_s)
    for ax in (ax_d, ax_h):
        _legend(ax)
    rate = float(np.mean(series.detected)) if len(series.detected) else 0.0
    ribbon.set_title(f"{title}\ndistance and heading error (marker seen in {rate:.0%} of steps)")
    _finish_time_axis(ax_h, series)
    return fig


def _limit(limits: Mapping[str, float] | None, *names: str) -> float | None:
    if not limits:
        return None
    for n in names:
        val = limits.get(n)
        if val is not None and math.isfinite(float(val)):
            return float(val)
    return None


def commands_figure(
    series: Series,
    *,
    title: str,
    limits: Mapping[str, float] | None = None,
    time_to_goal_s: float | None = None,
) -> Figure:
    """Commanded v (and vy for a holonomic robot) and omega, with the saturation limits.

    ``limits`` keys (any subset): ``v_max``, ``v_min`` (default -v_max), ``vy_max``, ``w_max``
    (aliases ``max_v``, ``max_vy``, ``max_w``, ``omega_max``). Commands are zero-order hold,
    so they are drawn as steps.
    """
    has_vy = bool(np.any(np.abs(np.nan_to_num(series.vy)) > 1e-9))
    v_max = _limit(limits, "v_max", "max_v", "linear_max")
    v_min = _limit(limits, "v_min", "min_v")
    if v_min is None and v_max is not None:
        v_min = -v_max
    rows: list[tuple[Any, str, float | None, float | None]] = [(series.v, "v (m/s)", v_max, v_min)]
    if has_vy:
        vy_max = _limit(limits, "vy_max", "max_vy")
        rows.append((series.vy, "$v_y$ (m/s)", vy_max, None if vy_max is None else -vy_max))
    w_max = _limit(limits, "w_max", "max_w", "omega_max", "angular_max")
    rows.append((series.w, "ω (rad/s)", w_max, None if w_max is None else -w_max))
    fig = Figure(figsize=(10, 2.3 * len(rows) + 1.8), dpi=DPI, layout="constrained")
    ribbon, axes, _ = _time_axes(fig, len(rows), series)
    for ax, (values, label, hi, lo) in zip(axes, rows, strict=True):
        ax.axhline(0.0, color="0.3", lw=0.8, zorder=1)
        if len(series.t):
            ax.step(
                series.t,
                values,
                where="post",
                color=LINE,
                lw=1.6,
                zorder=4,
                label=label.split(" (")[0],
            )
        else:
            _no_data(ax, "no control steps recorded")
        lims = [x for x in (hi, lo) if x is not None]
        for k, lim in enumerate(lims):
            ax.axhline(
                lim, color=LIMIT, lw=1.2, ls="--", zorder=3, label="limit" if k == 0 else None
            )
        if lims:
            finite = values[np.isfinite(values)]
            top = max([*lims, *(finite.tolist() or [0.0]), 0.0])
            bottom = min([*lims, *(finite.tolist() or [0.0]), 0.0])
            pad = 0.08 * max(top - bottom, 1e-6)
            ax.set_ylim(bottom - pad, top + pad)
        ax.set_ylabel(label)
    _goal_line(axes, time_to_goal_s)
    for ax in axes:
        _legend(ax)
    ribbon.set_title(f"{title}\ncommanded velocities")
    _finish_time_axis(axes[-1], series)
    return fig


def trajectory_figure(series: Series, geometry: SceneGeometry, *, title: str) -> Figure:
    """Top view (world frame, equal axes): the ground-truth path coloured by time, markers
    with the direction they face, obstacles, walls, the planned path and the goal."""
    fig = Figure(figsize=(8, 7.2), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    ax.set_aspect("equal", adjustable="datalim")
    for wall in geometry.walls:
        ax.plot(wall[:, 0], wall[:, 1], color="0.2", lw=3, solid_capstyle="butt", zorder=2)
    for k, poly in enumerate(geometry.obstacles):
        if len(poly) >= 3:
            ax.add_patch(
                Polygon(
                    poly,
                    closed=True,
                    fc="0.6",
                    ec="0.3",
                    alpha=0.8,
                    zorder=2,
                    label="obstacle" if k == 0 else None,
                )
            )
        else:
            ax.plot(poly[:, 0], poly[:, 1], color="0.4", lw=2, zorder=2)
    if geometry.planned_path is not None and len(geometry.planned_path):
        p = geometry.planned_path
        ax.plot(p[:, 0], p[:, 1], ls="--", color="#e67e22", lw=1.8, zorder=3, label="planned path")
    ok = np.all(np.isfinite(series.odom_xy), axis=1)
    if np.count_nonzero(ok) >= 2:
        o = series.odom_xy[ok]
        ax.plot(o[:, 0], o[:, 1], ls=":", color="0.35", lw=1.4, zorder=3, label="odometry")
    ok = np.all(np.isfinite(series.xy), axis=1)
    xy, t = series.xy[ok], series.t[ok]
    if len(xy) >= 2:
        segs = np.stack([xy[:-1], xy[1:]], axis=1)
        lc = LineCollection(list(segs), cmap="viridis", lw=2.6, zorder=4)
        lc.set_array(t[:-1])
        ax.add_collection(lc)
        cbar = fig.colorbar(lc, ax=ax, shrink=0.8, pad=0.01)
        cbar.set_label("time (s)")
    if len(xy):
        ax.plot(
            *xy[0], "o", ms=9, mfc="#2ecc71", mec="k", zorder=6, label=f"start (t={t[0]:.1f} s)"
        )
        ax.plot(
            *xy[-1], "s", ms=9, mfc="#e74c3c", mec="k", zorder=6, label=f"end (t={t[-1]:.1f} s)"
        )
    arrow = 0.06 * _extent(series, geometry)  # arrows scale with the arena
    poses = series.poses[ok] if len(series.poses) == len(ok) else np.empty((0, 3))
    for idx in (0, -1) if len(poses) else ():
        px, py, pth = poses[idx]
        if math.isfinite(pth):  # heading at start and end
            ax.annotate(
                "",
                xy=(px + arrow * math.cos(pth), py + arrow * math.sin(pth)),
                xytext=(px, py),
                arrowprops={"arrowstyle": "-|>", "color": "k", "lw": 1.3},
                zorder=6,
            )
    for k, m in enumerate(geometry.markers):
        # the marker's face is a segment across its normal; the arrow is where it looks
        c, s = math.cos(m.yaw), math.sin(m.yaw)
        h = m.size / 2
        ax.plot(
            [m.x + s * h, m.x - s * h],
            [m.y - c * h, m.y + c * h],
            color="k",
            lw=4,
            solid_capstyle="butt",
            zorder=5,
        )
        ax.annotate(
            "",
            xy=(m.x + c * max(arrow, 2 * m.size), m.y + s * max(arrow, 2 * m.size)),
            xytext=(m.x, m.y),
            arrowprops={"arrowstyle": "-|>", "color": "#8e44ad", "lw": 1.5},
            zorder=5,
        )
        ax.annotate(
            f"id {m.id}",
            (m.x, m.y),
            xytext=(6, 6),
            textcoords="offset points",
            fontsize="small",
            color="#8e44ad",
            zorder=6,
        )
        if k == 0:
            ax.plot([], [], color="k", lw=4, label="marker (arrow: facing)")
    if geometry.goal is not None:
        gx, gy, gth = geometry.goal
        ax.plot(gx, gy, "*", ms=18, mfc="gold", mec="k", zorder=7, label="goal")
        if gth is not None:
            ax.annotate(
                "",
                xy=(gx + arrow * math.cos(gth), gy + arrow * math.sin(gth)),
                xytext=(gx, gy),
                arrowprops={"arrowstyle": "-|>", "color": "goldenrod", "lw": 2},
                zorder=7,
            )
    if not len(xy) and not geometry.markers and geometry.goal is None:
        _no_data(ax, "no ground-truth pose recorded")
    ax.margins(0.08)
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.35)
    ax.set_title(f"{title}\ntop view")
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(
            handles, labels, loc="outside lower center", ncols=4, fontsize="small", frameon=False
        )
    return fig


def _extent(series: Series, geometry: SceneGeometry) -> float:
    """Size (m) of the area the top view shows: the larger side of the bounding box."""
    parts = [series.xy, series.odom_xy, *geometry.obstacles, *geometry.walls]
    parts.append(np.array([[m.x, m.y] for m in geometry.markers]).reshape(-1, 2))
    if geometry.goal is not None:
        parts.append(np.array([geometry.goal[:2]]))
    if geometry.planned_path is not None:
        parts.append(geometry.planned_path)
    pts = np.concatenate([p.reshape(-1, 2) for p in parts])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 2:
        return 1.0
    return float(max(np.ptp(pts, axis=0).max(), 0.5))


def save(fig: Figure, path: Any) -> None:
    """Write ``fig`` as PNG at the report resolution."""
    fig.savefig(path, dpi=DPI, facecolor="white")
