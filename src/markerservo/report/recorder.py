"""The run recorder: one object taps every stage and writes the run directory.

Files (docs/design.md, issue "The run directory"):

- ``video.mp4``      H.264 camera feed with the overlay (see :mod:`.overlay`)
- ``errors.png``     the behaviour's own figure (``plots.figures``): seed 000's distance
                     and heading error for chase, the heading to the marker and moving or
                     stopped for search-and-stop, box / gripper / Thymio for pick-and-follow
- ``commands.png``   v (vy) and omega over time, with the limits
- ``trajectory.png`` top view: true paths (the robot's, and whatever else moved), odometry,
                     markers, obstacles, goal
- ``map.png``        a run with a plan (overhead-nav): the plan on a metric map
- ``timeseries.csv`` every step's numbers, units in the header (``report.timeseries``)
- ``plots.json``     what the figures need besides the time series (titles, bands, scene
                     geometry): ``markerservo report`` redraws the figures from the two
- ``metrics.json``   outcome and numbers (never NaN: missing values are ``null``)
- ``events.jsonl``   one JSON object per line, written and flushed as it happens

The recorder is a shell around plain data: callers hand it numbers, images and strings,
never simulator or behaviour objects. ``close`` is safe in a ``finally:`` after Ctrl-C.

>>> rec = RunRecorder("runs/chase-000", behavior="chase", scene="corridor", seed=0,
...                   fps=30)                             # doctest: +SKIP
>>> try:                                                  # doctest: +SKIP
...     for step in loop:
...         rec.sample(t, state=s, command=(v, 0, w), telemetry=tel, detected=seen)
...         rec.frame(t, annotated)
...     metrics = rec.close(success=True, reason="stopped at the marker")
... finally:
...     rec.close(success=False, reason="interrupted by user", interrupted=True)
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import IO, Any

import cv2
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from markerservo.errors import MarkerServoError, OutputError
from markerservo.report import plots
from markerservo.report.data import (
    MarkerPlacement,
    RunInfo,
    Sample,
    SceneGeometry,
    Series,
    json_safe,
    last_finite,
    path_length,
    polygon,
)
from markerservo.report.html import REPORT as REPORT_HTML
from markerservo.report.html import write_html
from markerservo.report.overlay import CommandLike, command_tuple
from markerservo.report.timeseries import TIMESERIES, write_csv
from markerservo.report.video import BackgroundVideo, FrameJob, VideoWriter

VIDEO = "video.mp4"
ERRORS = "errors.png"
COMMANDS = "commands.png"
TRAJECTORY = "trajectory.png"
METRICS = "metrics.json"
EVENTS = "events.jsonl"
PLOTS_JSON = "plots.json"
FIGURE_STEMS = ("errors", "commands", "trajectory", "map")
# Everything a run may leave behind (``markerservo report``'s PDF and SVG copies too); a new
# run in the same directory removes these first so an old plot can never pass for a new one.
KNOWN_OUTPUTS = (
    VIDEO, ERRORS, COMMANDS, TRAJECTORY, METRICS, EVENTS, "map.png", TIMESERIES, PLOTS_JSON,
    REPORT_HTML,
    *(f"{stem}.{fmt}" for stem in FIGURE_STEMS for fmt in ("pdf", "svg")),
)  # fmt: skip
DEFAULT_GOAL_STATES = frozenset({"STOPPED", "DONE"})
INTERRUPTED_REASON = "interrupted by user"

FigureHook = Callable[[Figure, "RunRecorder"], None]


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _remove_file(path: Path) -> None:
    """Delete a regular file (a directory or a missing file is left as it is)."""
    if path.is_file() or path.is_symlink():
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


class RunRecorder:
    """Collect one run and write its directory.

    ``out_dir`` is created; the files of an earlier run there (the names above, plus the
    extra images its ``metrics.json`` lists with their digests, while unchanged) are
    deleted first, other files are left.
    ``limits`` are drawn on ``commands.png`` (keys ``v_max``, ``vy_max``, ``w_max``,
    ``v_min``) and copied into ``metrics.json``. ``t_start`` is the clock value at which the
    run starts (0 in the simulator; the first stamp on a live robot): ``sim_time_s`` and
    ``time_to_goal_s`` are measured from it.

    With ``state_events`` a change of the sampled state is logged as a ``state`` event. A
    caller that logs its own (e.g. a behaviour's ``Transition`` with its ``why``) writes
    ``event(tr.t, "state", **tr.to_dict())`` before the step's ``sample``: the recorder
    then sees no change and writes no duplicate (or pass ``state_events=False``).
    ``figures=False`` skips the PNGs (batch sweeps); ``video=False`` the video.
    ``background_video`` encodes the video on a worker thread (``BackgroundVideo``: the
    caller waits only when it is several frames behind; ``frame_later`` also draws there).

    ``parameters`` (the behaviour's headline parameters, formatted with units), ``goal_kind``
    and ``goal_distance_m`` (the behaviour's ``Goal``) and ``marker_tracks`` (the track a
    marker moves with) are for the figures: they pick the behaviour's own and title them
    (``RunInfo``); ``parameters`` is also copied into ``metrics.json``.
    """

    def __init__(
        self,
        out_dir: str | Path,
        *,
        behavior: str,
        scene: str,
        seed: int,
        fps: float,
        video: bool = True,
        limits: Mapping[str, float] | None = None,
        goal_states: Iterable[str] = DEFAULT_GOAL_STATES,
        distance_tolerance_m: float | None = 0.05,
        heading_tolerance_rad: float | None = math.radians(10.0),
        t_start: float = 0.0,
        state_events: bool = True,
        figures: bool = True,
        parameters: Mapping[str, str] | None = None,
        goal_kind: str = "none",
        goal_distance_m: float | None = None,
        marker_tracks: Mapping[int, str] | None = None,
        background_video: bool = False,
    ) -> None:
        if not (math.isfinite(fps) and fps > 0):
            raise MarkerServoError(f"recorder frame rate must be positive, got {fps!r}")
        self.out_dir = Path(out_dir)
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise MarkerServoError(f"run directory {self.out_dir} exists and is not a directory")
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise MarkerServoError(f"cannot create run directory {self.out_dir}: {exc}") from exc
        self._clear_previous_run()
        self.behavior = str(behavior)
        self.scene = str(scene)
        self.seed = int(seed)
        self.fps = float(fps)
        self.limits = dict(limits or {})
        self.goal_states = frozenset(goal_states)
        self.distance_tolerance_m = distance_tolerance_m
        self.heading_tolerance_rad = heading_tolerance_rad
        self.t_start = float(t_start)
        self.state_events = bool(state_events)
        self.figures = bool(figures)
        self.parameters = {str(k): str(v) for k, v in (parameters or {}).items()}
        self.goal_kind = str(goal_kind)
        self.goal_distance_m = goal_distance_m
        self.marker_tracks = {int(k): str(v) for k, v in (marker_tracks or {}).items()}
        self.samples: list[Sample] = []
        self.geometry = SceneGeometry()
        self._figure_hooks: dict[str, FigureHook] = {}
        self._images: dict[str, NDArray[np.uint8]] = {}
        self._t0_wall = time.monotonic()
        self._last_t = self.t_start
        self._last_state: str | None = None
        self._metrics: dict[str, Any] | None = None
        self._video: VideoWriter | BackgroundVideo | None = None
        if video:
            # x264's fastest preset on one thread: 4x cheaper than veryfast and the same
            # PSNR (~43 dB on rendered runs) in twice the bytes (~2 kB a frame)
            writer = VideoWriter(self.out_dir / VIDEO, self.fps, preset="ultrafast",
                                 tune="zerolatency", threads=1)  # fmt: skip
            self._video = BackgroundVideo(writer) if background_video else writer
        self._last_frame_shape: tuple[int, int] | None = None
        self._events_bytes = 0  # of whole lines on disk
        self._lost: set[str] = set()  # outputs given up after a write failed (disk full)
        self._cut = False  # events.jsonl ends early (at its last whole line)
        self._failed_early: list[tuple[str, BaseException]] = []  # during the run
        # line-buffered: every event is a complete line on disk as soon as it is written
        self._events: IO[str] | None = open(  # noqa: SIM115 - closed in close()
            self.out_dir / EVENTS, "w", encoding="utf-8", buffering=1
        )
        self.event(self.t_start, "start", behavior=self.behavior, scene=self.scene, seed=self.seed)

    # -- input -----------------------------------------------------------------------------

    def _clear_previous_run(self) -> None:
        """Remove an earlier run's files: the recorder's own names, and the extra images a
        run listed in its metrics.json, each only while it is byte for byte what that run
        wrote (``file_digests``): a file a user put there, or changed, is never deleted."""
        try:
            old = json.loads((self.out_dir / METRICS).read_text(encoding="utf-8"))
            digests = old.get("file_digests", {}) if isinstance(old, dict) else {}
        except (OSError, ValueError):
            digests = {}
        for name in KNOWN_OUTPUTS:
            _remove_file(self.out_dir / name)
        if not isinstance(digests, dict):
            return
        for name, digest in digests.items():
            path = self.out_dir / str(name)
            if (isinstance(name, str) and name == Path(name).name and name not in ("", ".", "..")
                    and path.is_file() and not path.is_symlink() and _digest(path) == digest):  # fmt: skip
                _remove_file(path)

    def _check_open(self) -> None:
        if self._metrics is not None:
            raise MarkerServoError(f"run {self.out_dir} is closed; start a new RunRecorder")

    def frame(self, t: float, image_bgr: NDArray[Any]) -> None:
        """Append one (already annotated, see :func:`.overlay.annotate`) video frame.

        Frames play back at the constructor's ``fps`` (``t`` is not used for timing); the
        call is a no-op with ``video=False``.
        """
        self._check_open()
        self._last_frame_shape = (int(np.shape(image_bgr)[1]), int(np.shape(image_bgr)[0]))
        if self._video is not None:
            try:
                self._video.write(image_bgr)
            except OutputError as exc:
                self._drop_video()
                self._failed_early.append((VIDEO, exc))
                raise

    def frame_later(self, t: float, job: FrameJob, size: tuple[int, int]) -> None:
        """Append the frame ``job()`` returns, made on the video's worker thread with
        ``background_video`` (else now): the overlay is drawn off the caller's thread.
        ``job`` must hold its own copies; ``size`` is the frame's (width, height)."""
        self._check_open()
        self._last_frame_shape = (int(size[0]), int(size[1]))
        if self._video is None:
            return
        try:
            if isinstance(self._video, BackgroundVideo):
                self._video.submit(job)
            else:
                self._video.write(job())
        except OutputError as exc:
            self._drop_video()
            self._failed_early.append((VIDEO, exc))
            raise

    def sample(
        self,
        t: float,
        *,
        state: str,
        command: CommandLike,
        telemetry: Mapping[str, float | None] | None = None,
        detected: bool = False,
        robot_pose: Sequence[float] | None = None,
        odometry_pose: Sequence[float] | None = None,
        target_xy: Sequence[float] | None = None,
        gripper: str | None = None,
        truth: Mapping[str, float | None] | None = None,
        tracks: Mapping[str, Sequence[float]] | None = None,
    ) -> None:
        """One control step. ``command`` is a :class:`Command`, (v, w) or (v, vy, w).

        ``telemetry`` carries the behaviour's numbers (``distance_error_m``,
        ``heading_error_rad``, anything else); None/NaN means "not known at this step".
        ``robot_pose`` is ground truth (x, y, theta), used only for the plots, as are
        ``truth`` (numbers by name) and ``tracks`` (the true planar poses of other things
        that move, by name). ``target_xy`` is the target marker in base_link as perceived
        (x_R, y_R); ``gripper`` the last gripper request ("open" / "close").
        A change of ``state`` is written to ``events.jsonl`` as a ``state`` event.
        """
        self._check_open()
        v, vy, w = command_tuple(command)
        tel = {str(k): (math.nan if x is None else float(x)) for k, x in (telemetry or {}).items()}
        s = Sample(
            t=float(t),
            state=str(state),
            v=v,
            vy=vy,
            w=w,
            telemetry=tel,
            detected=bool(detected),
            robot_pose=_pose3(robot_pose),
            odometry_pose=_pose3(odometry_pose),
            target_xy=None if target_xy is None else (float(target_xy[0]), float(target_xy[1])),
            gripper=gripper,
            truth={str(k): math.nan if x is None else float(x) for k, x in (truth or {}).items()},
            tracks={str(k): p3 for k, p in (tracks or {}).items() if (p3 := _pose3(p)) is not None},
        )
        self.samples.append(s)
        if math.isfinite(s.t):
            self._last_t = max(self._last_t, s.t)
        if s.state != self._last_state:
            if self.state_events:
                self.event(s.t, "state", **{"from": self._last_state, "to": s.state})
            self._last_state = s.state

    def event(self, t: float, kind: str, /, **data: Any) -> None:
        """Write ``{"t": t, "kind": kind, **data}`` as one line of ``events.jsonl`` now.

        ``t`` and ``kind`` are positional, so ``data`` may itself hold (ignored) ``t``/``kind``
        keys, e.g. ``rec.event(tr.t, "state", **tr.to_dict())``.
        """
        if self._events is None:
            return
        self._last_t = max(self._last_t, float(t)) if math.isfinite(t) else self._last_t
        if kind == "state" and isinstance(data.get("to"), str):
            self._last_state = data["to"]
        row = {"t": t, "kind": kind, **{k: v for k, v in data.items() if k not in ("t", "kind")}}
        line = json.dumps(json_safe(row), allow_nan=False) + "\n"
        try:
            self._events.write(line)
        except OSError as exc:  # e.g. no space left: keep the lines that are whole
            self._drop_events()
            err = OutputError(f"cannot write {self.out_dir / EVENTS}: {exc}")
            self._failed_early.append((EVENTS, err))
            raise err from exc
        self._events_bytes += len(line.encode("utf-8"))

    def _drop_events(self) -> None:
        """Stop writing events.jsonl after a failed write and cut it back to its last whole
        line (truncating needs no space), so what is on disk stays valid JSON lines."""
        events, self._events = self._events, None
        if events is not None:
            with contextlib.suppress(OSError):
                events.close()  # flushing the rest may fail again
        with contextlib.suppress(OSError):
            os.truncate(self.out_dir / EVENTS, self._events_bytes)
        self._cut = True

    def _drop_video(self) -> None:
        """A video that failed to write is removed, not left unplayable."""
        video, self._video = self._video, None
        if video is not None:
            video.discard()
        self._lost.add(VIDEO)

    def set_scene_geometry(
        self,
        markers: Iterable[Sequence[float]] = (),
        obstacles: Iterable[Any] = (),
        goal: Sequence[float] | None = None,
        walls: Iterable[Any] = (),
    ) -> None:
        """World geometry for ``trajectory.png``.

        ``markers``: (id, x, y, yaw) or (id, x, y, yaw, size); yaw is the direction the face
        looks. ``obstacles``: polygons (lists of (x, y)) or rects (xmin, ymin, xmax, ymax).
        ``walls``: polylines (lists of (x, y)) or segments ((x0, y0), (x1, y1)).
        ``goal``: (x, y) or (x, y, heading).
        """
        try:
            self.geometry.markers = [
                MarkerPlacement(
                    int(m[0]), float(m[1]), float(m[2]), float(m[3]), *(float(x) for x in m[4:5])
                )
                for m in markers
            ]
            self.geometry.obstacles = [polygon(o) for o in obstacles]
            self.geometry.walls = [polygon(w) for w in walls]
        except (ValueError, TypeError, IndexError) as exc:
            raise MarkerServoError(f"bad scene geometry for the trajectory plot: {exc}") from exc
        if goal is None:
            self.geometry.goal = None
        else:
            g = [float(x) for x in goal]
            if len(g) not in (2, 3):
                raise MarkerServoError(f"the goal is (x, y) or (x, y, heading), got {goal!r}")
            self.geometry.goal = (g[0], g[1], g[2] if len(g) == 3 else None)

    def set_planned_path(self, points: Sequence[Sequence[float]] | None) -> None:
        """The planner's path (world x, y); drawn dashed on ``trajectory.png``."""
        if points is None or len(points) == 0:
            self.geometry.planned_path = None
            return
        try:
            self.geometry.planned_path = polygon(np.asarray(points, dtype=np.float64)[:, :2])
        except (ValueError, IndexError) as exc:
            raise MarkerServoError(f"a planned path is a list of (x, y) points: {exc}") from exc

    def add_figure(self, name: str, draw: FigureHook) -> None:
        """Also write ``name`` (a ``.png`` in the run directory) at close: ``draw(fig, rec)``
        fills an empty :class:`Figure`, e.g. ``map.png`` for overhead navigation."""
        self._figure_hooks[_png_name(name)] = draw

    def add_image(self, name: str, image_bgr: NDArray[Any]) -> None:
        """Also write an image the caller rendered itself (BGR) as ``name`` at close."""
        self._images[_png_name(name)] = np.asarray(image_bgr).copy()

    # -- output ----------------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        return self._metrics is not None

    def series(self) -> Series:
        return Series.of(self.samples)

    def metrics(
        self,
        *,
        success: bool,
        reason: str,
        interrupted: bool = False,
        extra: Mapping[str, Any] | None = None,
    ) -> dict[str, Any]:
        """The metrics of the samples so far (pure: writes nothing)."""
        s = self.series()
        t_goal = None
        if success:
            idx = [i for i, st in enumerate(s.states) if st in self.goal_states]
            t_goal = float(s.t[idx[0]]) - self.t_start if idx else None
        sim_time = float(s.t[-1]) - self.t_start if len(s.t) else 0.0
        heading = last_finite(s.heading_error_rad)
        m: dict[str, Any] = {
            "behavior": self.behavior,
            "scene": self.scene,
            "seed": self.seed,
            "success": bool(success),
            "reason": reason,
            "interrupted": bool(interrupted),
            "sim_time_s": sim_time,
            "wall_time_s": time.monotonic() - self._t0_wall,
            "time_to_goal_s": t_goal,
            "final_distance_error_m": last_finite(s.distance_error_m),
            "final_heading_error_deg": None if heading is None else math.degrees(heading),
            "detection_rate": float(np.mean(s.detected)) if len(s.detected) else 0.0,
            "frames": len(self.samples),
            "video_frames": self._video.frames if self._video is not None else 0,
            "final_state": s.states[-1] if s.states else None,
            "driven_path_length_m": path_length(s.xy),
        }
        if self.geometry.planned_path is not None:
            m["planned_path_length_m"] = path_length(self.geometry.planned_path)
        if self.limits:
            m["limits"] = dict(self.limits)
        if self.parameters:
            m["parameters"] = dict(self.parameters)
        m.update(extra or {})
        return m

    def close(
        self,
        *,
        success: bool,
        reason: str = "",
        extra_metrics: Mapping[str, Any] | None = None,
        interrupted: bool = False,
    ) -> dict[str, Any]:
        """Finish the video, write the plots and ``metrics.json``; return the metrics.

        Idempotent: a second call returns the first call's metrics and writes nothing, so
        the normal path and a ``finally:`` can both call it. Every file is attempted even if
        one fails; the first failure is re-raised afterwards (not when ``interrupted``, so a
        Ctrl-C is never masked) and listed under ``report_errors`` in the metrics. A Ctrl-C
        during ``close`` skips the remaining figures, still writes ``events.jsonl`` and
        ``metrics.json``, then propagates.
        """
        if self._metrics is not None:
            return self._metrics
        if interrupted and not reason:
            reason = INTERRUPTED_REASON
        failures: list[tuple[str, BaseException]] = list(self._failed_early)
        written: list[str] = []

        second_ctrl_c: list[KeyboardInterrupt] = []

        def attempt(name: str, fn: Callable[[], object]) -> None:
            if second_ctrl_c:  # the user insists: skip the slow plots, still write metrics
                failures.append((name, KeyboardInterrupt("skipped after a second Ctrl-C")))
                return
            try:
                fn()
                written.append(name)
            except KeyboardInterrupt as exc:
                second_ctrl_c.append(exc)
                failures.append((name, exc))
            except Exception as exc:
                failures.append((name, exc))
                if isinstance(exc, (OSError, OutputError)):  # half a file is no file
                    self._lost.add(name)
                    if name == VIDEO and self._video is not None:
                        self._video.discard()
                    else:
                        _remove_file(self.out_dir / name)

        if self._video is not None:
            attempt(VIDEO, self._finish_video)
        s = self.series()
        m = self.metrics(
            success=success, reason=reason, interrupted=interrupted, extra=extra_metrics
        )
        t_goal = m["time_to_goal_s"]
        info = self.run_info(None if t_goal is None else float(t_goal) + self.t_start)
        # the data first: a figure that fails still leaves what it would have drawn
        attempt(TIMESERIES, partial(write_csv, s, self.out_dir / TIMESERIES))
        attempt(PLOTS_JSON, partial(self._write_plots_json, info))
        if self.figures:
            for stem, make in plots.figures(s, self.geometry, info).items():
                name = f"{stem}.png"
                if name not in self._figure_hooks:  # a caller's own figure of that name wins
                    attempt(name, partial(self._draw, make, name))
            for name, hook in self._figure_hooks.items():
                attempt(name, partial(self._run_hook, name, hook))
        for name, img in self._images.items():
            attempt(name, partial(self._write_image, name, img))
        self._end_events(failures, success=bool(success), reason=reason,
                         interrupted=bool(interrupted))  # fmt: skip
        written.append(EVENTS)
        safe = self._finish_metrics(m, written, failures, attempt, skip_page=bool(second_ctrl_c))
        self._metrics = safe
        if second_ctrl_c:
            raise second_ctrl_c[0]
        if self._lost or self._cut:
            raise OutputError(self._lost_message(failures, written))
        if failures:
            name, exc = failures[0]
            if interrupted:
                warnings.warn(f"could not write {name}: {exc}", RuntimeWarning, stacklevel=2)
            else:
                raise exc
        return safe

    def _finish_metrics(
        self,
        m: dict[str, Any],
        written: list[str],
        failures: list[tuple[str, BaseException]],
        attempt: Callable[[str, Callable[[], object]], None],
        skip_page: bool,
    ) -> Any:
        """metrics.json (atomically), then report.html, which shows it; returns the metrics."""
        if failures:
            m["report_errors"] = {n: f"{type(e).__name__}: {e}" for n, e in failures}
        m["files"] = [*written, METRICS, REPORT_HTML]
        # what this run wrote beyond the fixed names, so that the next run in this folder
        # removes exactly those files (and nothing a user put beside them)
        m["file_digests"] = {
            n: _digest(self.out_dir / n) for n in written
            if n not in KNOWN_OUTPUTS and (self.out_dir / n).is_file()
        }  # fmt: skip
        m["wall_time_s"] = time.monotonic() - self._t0_wall
        safe = json_safe(m)
        self._write_metrics(json.dumps(safe, indent=2, allow_nan=False), failures)
        if not skip_page:  # the page shows metrics.json, so it comes last
            attempt(REPORT_HTML, partial(write_html, self.out_dir))
        if REPORT_HTML not in written:  # metrics.json must not list a page that is not there
            m["files"].remove(REPORT_HTML)
            m.setdefault("report_errors", {}).update(
                {n: f"{type(e).__name__}: {e}" for n, e in failures if n == REPORT_HTML}
            )
            safe = json_safe(m)
            self._write_metrics(json.dumps(safe, indent=2, allow_nan=False), failures)
        return safe

    def _end_events(self, failures: list[tuple[str, BaseException]], **end: Any) -> None:
        """The closing ``end`` event, then events.jsonl closed (its failure noted)."""
        try:
            self.event(self._last_t, "end", **end)
            if self._events is not None:
                self._events.close()
                self._events = None
        except (OSError, OutputError) as err:
            failures.append((EVENTS, err))
            self._drop_events()

    def _write_metrics(self, text: str, failures: list[tuple[str, BaseException]]) -> None:
        # atomic: a reader (or a crash, or a full disk) never sees half a metrics.json
        tmp = self.out_dir / f".{METRICS}.tmp"
        try:
            tmp.write_text(text + "\n", encoding="utf-8")
            os.replace(tmp, self.out_dir / METRICS)
        except OSError as err:
            _remove_file(tmp)
            failures.append((METRICS, err))
            self._lost.add(METRICS)

    def _lost_message(self, failures: list[tuple[str, BaseException]], written: list[str]) -> str:
        """One line: what could not be written and why, what the directory keeps."""
        why = next((e for _, e in failures if isinstance(e, (OSError, OutputError))), None)
        cause = why.strerror if isinstance(why, OSError) and why.strerror else str(why or "")
        if isinstance(why, OutputError) and isinstance(why.__cause__, OSError):
            cause = why.__cause__.strerror or cause
        lost = sorted(self._lost | ({EVENTS} if self._cut else set()))
        kept = [n for n in [*written, METRICS] if n not in self._lost]
        cut = f" ({EVENTS} up to its last whole line)" if self._cut else ""
        return (f"could not write {', '.join(lost)} in {self.out_dir}/ ({cause}); it keeps "
                f"{', '.join(kept) or 'nothing'}{cut}, each valid; free some space or choose "
                "another --out")  # fmt: skip

    def _finish_video(self) -> None:
        assert self._video is not None
        if self._video.frames == 0:
            # keep the directory complete (a run stopped before its first frame still has a
            # playable video): one dark card saying so, at the last known frame size
            w, h = self._last_frame_shape or (640, 480)
            card = np.full((h, w, 3), 32, dtype=np.uint8)
            cv2.putText(
                card,
                "no camera frames recorded",
                (20, h // 2),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.7,
                (230, 230, 230),
                1,
                cv2.LINE_AA,
            )
            self._video.write(card)
        self._video.close()

    def run_info(self, time_to_goal_s: float | None = None) -> RunInfo:
        """What ran, for the figures (``time_to_goal_s`` on the samples' clock)."""
        return RunInfo(
            behavior=self.behavior, scene=self.scene, seed=self.seed,
            parameters=self.parameters, goal_kind=self.goal_kind,
            goal_distance_m=self.goal_distance_m,
            distance_tolerance_m=self.distance_tolerance_m,
            heading_tolerance_rad=self.heading_tolerance_rad, limits=self.limits,
            time_to_goal_s=time_to_goal_s, marker_tracks=self.marker_tracks,
        )  # fmt: skip

    def _write_plots_json(self, info: RunInfo) -> None:
        doc = {"info": info.to_json(), "geometry": self.geometry.to_json()}
        text = json.dumps(json_safe(doc), indent=1, allow_nan=False)
        (self.out_dir / PLOTS_JSON).write_text(text + "\n", encoding="utf-8")

    def _draw(self, make: Callable[[], Figure], name: str) -> None:
        self._save(make(), name)

    def _save(self, fig: Figure, name: str) -> None:
        plots.save(fig, self.out_dir / name)

    def _run_hook(self, name: str, hook: FigureHook) -> None:
        fig = Figure(figsize=(8, 7), dpi=plots.DPI, layout="constrained")
        hook(fig, self)
        self._save(fig, name)

    def _write_image(self, name: str, img: NDArray[Any]) -> None:
        if not cv2.imwrite(str(self.out_dir / name), img):
            raise MarkerServoError(f"could not write image {self.out_dir / name}")


def _pose3(p: Sequence[float] | None) -> tuple[float, float, float] | None:
    if p is None:
        return None
    vals = [float(x) for x in p]
    if len(vals) == 2:
        vals.append(math.nan)
    if len(vals) != 3:
        raise MarkerServoError(f"a planar pose is (x, y, theta), got {p!r}")
    return (vals[0], vals[1], vals[2])


def _png_name(name: str) -> str:
    if "/" in name or "\\" in name or not name.endswith(".png"):
        raise MarkerServoError(f"an extra figure is a file name ending in .png, got {name!r}")
    if name in KNOWN_OUTPUTS and name != "map.png":
        raise MarkerServoError(f"{name} is one of the recorder's own files; pick another name")
    return name
