"""Plain data the recorder collects and the plots read: no I/O here."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

Point = tuple[float, float]


@dataclass(frozen=True)
class Sample:
    """One control step as the recorder saw it."""

    t: float
    state: str
    v: float
    vy: float
    w: float
    telemetry: Mapping[str, float]
    detected: bool
    robot_pose: tuple[float, float, float] | None = None  # ground truth (x, y, theta)
    odometry_pose: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class MarkerPlacement:
    """A marker seen from above: ``yaw`` is the direction its face looks (its +z normal)."""

    id: int
    x: float
    y: float
    yaw: float
    size: float = 0.1


@dataclass
class SceneGeometry:
    """What the trajectory plot draws besides the path (world frame, metres)."""

    markers: list[MarkerPlacement] = field(default_factory=list)
    obstacles: list[NDArray[np.float64]] = field(default_factory=list)  # Nx2 polygons
    walls: list[NDArray[np.float64]] = field(default_factory=list)  # Nx2 polylines
    goal: tuple[float, float, float | None] | None = None  # (x, y, heading or None)
    planned_path: NDArray[np.float64] | None = None  # Nx2


def polygon(shape: Any) -> NDArray[np.float64]:
    """An Nx2 polygon from a point list, or from a rect ``(xmin, ymin, xmax, ymax)``."""
    arr = np.asarray(shape, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == 4:
        x0, y0, x1, y1 = arr
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)
    if arr.ndim == 2 and arr.shape[1] == 2 and arr.shape[0] >= 2:
        return arr
    raise ValueError(
        f"an obstacle or wall is a list of (x, y) points or a rect (xmin, ymin, xmax, ymax), "
        f"got an array of shape {arr.shape}"
    )


@dataclass(frozen=True)
class Series:
    """The samples as columns (NaN where a value is missing), for plots and metrics."""

    t: NDArray[np.float64]
    v: NDArray[np.float64]
    vy: NDArray[np.float64]
    w: NDArray[np.float64]
    distance_error_m: NDArray[np.float64]
    heading_error_rad: NDArray[np.float64]
    detected: NDArray[np.bool_]
    states: tuple[str, ...]
    poses: NDArray[np.float64]  # Nx3 ground truth (x, y, theta), NaN rows where unknown
    odom_poses: NDArray[np.float64]

    @property
    def xy(self) -> NDArray[np.float64]:
        return self.poses[:, :2]

    @property
    def odom_xy(self) -> NDArray[np.float64]:
        return self.odom_poses[:, :2]

    @staticmethod
    def of(samples: Sequence[Sample]) -> Series:
        def col(get: Any) -> NDArray[np.float64]:
            return np.array([_finite_or_nan(get(s)) for s in samples], dtype=np.float64)

        def poses(get: Any) -> NDArray[np.float64]:
            rows = [tuple(p) if (p := get(s)) is not None else (math.nan,) * 3 for s in samples]
            return np.array(rows, dtype=np.float64).reshape(-1, 3)

        return Series(
            t=col(lambda s: s.t),
            v=col(lambda s: s.v),
            vy=col(lambda s: s.vy),
            w=col(lambda s: s.w),
            distance_error_m=col(lambda s: s.telemetry.get("distance_error_m")),
            heading_error_rad=col(lambda s: s.telemetry.get("heading_error_rad")),
            detected=np.array([bool(s.detected) for s in samples], dtype=bool),
            states=tuple(s.state for s in samples),
            poses=poses(lambda s: s.robot_pose),
            odom_poses=poses(lambda s: s.odometry_pose),
        )

    def state_spans(self) -> list[tuple[str, float, float]]:
        """(state, t_start, t_end) runs of equal state; a span ends where the next begins."""
        spans: list[tuple[str, float, float]] = []
        if len(self.t) == 0:
            return spans
        start = 0
        for i in range(1, len(self.states) + 1):
            if i == len(self.states) or self.states[i] != self.states[start]:
                end_t = self.t[i] if i < len(self.t) else self.t[-1]
                spans.append((self.states[start], float(self.t[start]), float(end_t)))
                start = i
        return spans


def _finite_or_nan(x: Any) -> float:
    if x is None:
        return math.nan
    try:
        f = float(x)
    except (TypeError, ValueError):
        return math.nan
    return f if math.isfinite(f) else math.nan


def last_finite(values: NDArray[np.float64]) -> float | None:
    """The last finite entry, or None when there is none."""
    idx = np.flatnonzero(np.isfinite(values))
    return float(values[idx[-1]]) if idx.size else None


def path_length(xy: NDArray[np.float64]) -> float | None:
    """Length of a polyline through the finite rows (None with fewer than two)."""
    pts = xy[np.all(np.isfinite(xy), axis=1)]
    if len(pts) < 2:
        return None
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


def json_safe(value: Any) -> Any:
    """A JSON-ready copy: NaN/inf become None, numpy scalars/arrays and tuples plain types."""
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, list | tuple | set | frozenset):
        return [json_safe(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        f = float(value)
        return f if math.isfinite(f) else None
    if value is None or isinstance(value, str):
        return value
    return str(value)
