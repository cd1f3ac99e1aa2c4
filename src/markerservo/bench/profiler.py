"""Where a frame's time goes: stages of the real loop, and the OpenCV calls inside each.

``instrument`` wraps, for the duration of a ``with`` block, the functions that mark a
stage (``World.render_camera``, ``Detector.detect`` ...) and every OpenCV function
(module functions of ``cv2``, ``cv2.aruco``, ``cv2.fisheye`` and the calls of
``cv2.aruco.ArucoDetector`` objects made inside the block). A stage's time is exclusive:
a stage called from another (render inside the world's step) is not counted twice. The
OpenCV time of a stage is its floor: what the stage would cost with no Python around the
library calls. cProfile would give the same split, but its hook on every Python call
inflates exactly the Python part being measured; these wrappers cost one extra Python
call per wrapped call, and ``Profile.wrapper_s`` says how much that was.
"""

from __future__ import annotations

import threading
import time
import types
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import cv2

# the OpenCV namespaces whose functions are timed
_NAMESPACES = ("", "aruco", "fisheye")
_DETECTOR_CALLS = ("detectMarkers", "detectMarkersMultiDict", "refineDetectedMarkers")


@dataclass
class Profile:
    """Seconds per stage (exclusive) and of OpenCV inside it; calls per stage."""

    seconds: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    opencv_s: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    calls: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    opencv_calls: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    wrapper_s: float = 0.0  # the instrumentation's own estimated cost, inside the stages

    def per(self, n: int) -> dict[str, tuple[float, float]]:
        """(ms, OpenCV ms) per unit (a frame) of every stage."""
        return {s: (1e3 * self.seconds[s] / n, 1e3 * self.opencv_s.get(s, 0.0) / n)
                for s in self.seconds}  # fmt: skip


class _Clock:
    def __init__(self, profile: Profile, outside: str) -> None:
        self.p = profile
        self.stack: list[str] = []
        self.outside = outside  # OpenCV called outside every stage goes here
        self.child = [0.0]  # per open stage: time spent in the stages it called
        self.thread = threading.get_ident()  # stages are the loop thread's

    def stage(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            if threading.get_ident() != self.thread:
                return fn(*args, **kwargs)
            self.stack.append(name)
            self.child.append(0.0)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.perf_counter() - t0
                inner = self.child.pop()
                self.stack.pop()
                self.child[-1] += dt
                self.p.seconds[name] += dt - inner
                self.p.calls[name] += 1

        return timed

    def opencv(self, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                if threading.get_ident() != self.thread:
                    where = "other threads"  # e.g. a video encoder beside the loop
                else:
                    where = self.stack[-1] if self.stack else self.outside
                self.p.opencv_s[where] += time.perf_counter() - t0
                self.p.opencv_calls[where] += 1

        return timed


class _TimedDetector:
    """An ``ArucoDetector`` whose detection calls are timed (OpenCV's classes cannot be
    subclassed or patched, so the object is wrapped)."""

    def __init__(self, inner: Any, clock: _Clock) -> None:
        self._inner = inner
        for name in _DETECTOR_CALLS:
            if hasattr(inner, name):
                setattr(self, name, clock.opencv(getattr(inner, name)))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


def _wrapper_cost(clock: _Clock) -> float:
    """Seconds one wrapped call adds (a no-op through both wrappers, median of a batch)."""
    probe = Profile()
    c = _Clock(probe, "probe")
    nop = c.stage("probe", c.opencv(lambda: None))
    n = 2000
    t0 = time.perf_counter()
    for _ in range(n):
        nop()
    return (time.perf_counter() - t0) / n / 2


@contextmanager
def instrument(
    stages: Sequence[tuple[object, str, str]], outside: str = "outside"
) -> Iterator[Profile]:
    """Time ``stages`` — (owner, attribute, stage name): ``owner.attribute`` is replaced by
    a timed version — and every OpenCV function, until the block ends."""
    profile = Profile()
    clock = _Clock(profile, outside)
    saved: list[tuple[object, str, Any]] = []

    def patch(owner: object, attr: str, new: Any) -> None:
        saved.append((owner, attr, getattr(owner, attr)))
        setattr(owner, attr, new)

    try:
        for ns in _NAMESPACES:
            mod = getattr(cv2, ns) if ns else cv2
            for name in dir(mod):
                fn = getattr(mod, name)
                if isinstance(fn, types.BuiltinFunctionType):
                    patch(mod, name, clock.opencv(fn))
        make = cv2.aruco.ArucoDetector
        patch(cv2.aruco, "ArucoDetector", lambda *a, **k: _TimedDetector(make(*a, **k), clock))
        for owner, attr, name in stages:
            patch(owner, attr, clock.stage(name, getattr(owner, attr)))
        yield profile
    finally:
        for owner, attr, old in reversed(saved):
            setattr(owner, attr, old)
        calls = sum(profile.calls.values()) + sum(profile.opencv_calls.values())
        profile.wrapper_s = calls * _wrapper_cost(clock)
