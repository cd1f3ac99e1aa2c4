"""The run directory: H.264 video with overlay, plots, metrics.json, events.jsonl.

Names are imported lazily so ``markerservo.report.video`` does not pull in matplotlib.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from markerservo.report.overlay import annotate
    from markerservo.report.recorder import RunRecorder
    from markerservo.report.runs import summarize
    from markerservo.report.video import VideoWriter

__all__ = ["RunRecorder", "VideoWriter", "annotate", "summarize"]

_WHERE = {
    "RunRecorder": "recorder",
    "VideoWriter": "video",
    "annotate": "overlay",
    "summarize": "runs",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(import_module(f"markerservo.report.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'markerservo.report' has no attribute {name!r}")
