"""Detector diagnostics: input rate, detection rate and processing time per frame.

``FrameStats`` is pure (times are passed in) so the numbers are unit-tested; the node
publishes ``summary()`` every ``diagnostics_period`` seconds on ``markers/diagnostics``
(``diagnostic_msgs/DiagnosticArray`` when that package is importable, otherwise a
``std_msgs/String`` holding the same fields as JSON) and logs ``log_line()``.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass(frozen=True)
class StatsSummary:
    """One reporting window. Rates in Hz, times in ms, ``detection_rate`` in [0, 1]."""

    window_s: float
    frames_in: int
    frames_processed: int
    frames_with_markers: int
    markers: int
    input_rate_hz: float
    processed_rate_hz: float
    detection_rate: float
    markers_per_frame: float
    processing_ms_mean: float
    processing_ms_max: float
    errors: dict[str, int]
    camera_ready: bool

    @property
    def level(self) -> int:
        """0 OK, 1 WARN (no input, no camera or errors), as in diagnostic_msgs/DiagnosticStatus."""
        if self.frames_in == 0 or not self.camera_ready or self.errors:
            return 1
        return 0

    @property
    def status_message(self) -> str:
        if not self.camera_ready:
            return "no camera model (waiting for CameraInfo or camera_file)"
        if self.frames_in == 0:
            return "no images received"
        if self.errors:
            return "errors: " + ", ".join(f"{k} x{v}" for k, v in sorted(self.errors.items()))
        return "ok"

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for k, v in d.items():
            if isinstance(v, float):
                d[k] = round(v, 3) if math.isfinite(v) else None
        d["level"] = self.level
        d["message"] = self.status_message
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    def log_line(self) -> str:
        return (
            f"input {self.input_rate_hz:.1f} Hz, processed {self.processed_rate_hz:.1f} Hz, "
            f"markers in {100 * self.detection_rate:.0f}% of frames "
            f"({self.markers_per_frame:.2f}/frame), processing {self.processing_ms_mean:.1f} ms "
            f"mean / {self.processing_ms_max:.1f} ms max; {self.status_message}"
        )


@dataclass
class FrameStats:
    """Counts since the last ``summary(now, reset=True)``."""

    start: float = 0.0
    frames_in: int = 0
    frames_processed: int = 0
    frames_with_markers: int = 0
    markers: int = 0
    processing_total_s: float = 0.0
    processing_max_s: float = 0.0
    errors: Counter[str] = field(default_factory=Counter)

    def record_input(self) -> None:
        self.frames_in += 1

    def record_frame(self, processing_s: float, n_markers: int) -> None:
        self.frames_processed += 1
        self.markers += n_markers
        self.frames_with_markers += int(n_markers > 0)
        self.processing_total_s += processing_s
        self.processing_max_s = max(self.processing_max_s, processing_s)

    def record_error(self, kind: str) -> None:
        self.errors[kind] += 1

    def summary(self, now: float, camera_ready: bool, reset: bool = True) -> StatsSummary:
        window = max(now - self.start, 1e-9)
        n = self.frames_processed
        s = StatsSummary(
            window_s=window,
            frames_in=self.frames_in,
            frames_processed=n,
            frames_with_markers=self.frames_with_markers,
            markers=self.markers,
            input_rate_hz=self.frames_in / window,
            processed_rate_hz=n / window,
            detection_rate=self.frames_with_markers / n if n else 0.0,
            markers_per_frame=self.markers / n if n else 0.0,
            processing_ms_mean=1e3 * self.processing_total_s / n if n else 0.0,
            processing_ms_max=1e3 * self.processing_max_s,
            errors=dict(self.errors),
            camera_ready=camera_ready,
        )
        if reset:
            self.reset(now)
        return s

    def reset(self, now: float) -> None:
        fresh = FrameStats(start=now)
        self.__dict__.update(fresh.__dict__)


def diagnostic_array(summary: StatsSummary, header: Any, name: str, hardware_id: str) -> Any:
    """``diagnostic_msgs/DiagnosticArray`` for the summary, or None without that package."""
    from markerservo.ros._rclpy import optional_module

    mod = optional_module("diagnostic_msgs.msg")
    if mod is None:
        return None
    status = mod.DiagnosticStatus(
        level=bytes([summary.level]),
        name=name,
        message=summary.status_message,
        hardware_id=hardware_id,
    )
    status.values = [
        mod.KeyValue(key=k, value=json.dumps(v) if isinstance(v, dict) else str(v))
        for k, v in summary.to_dict().items()
        if k not in ("level", "message")
    ]
    arr = mod.DiagnosticArray()
    arr.header = header
    arr.status = [status]
    return arr
