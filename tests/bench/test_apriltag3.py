"""The AprilTag 3 reference is destroyed in the order AprilTag's C library needs.

pupil-apriltags 1.0.4's own Detector frees its tag families before the detector, so the C
library reads freed memory and the process aborts at random (pupil-labs/apriltags PR #65);
this crashed a pytest worker during `bench --quick`. Our subclass frees the detector first.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from markerservo.bench.apriltag3 import detector

pytest.importorskip("pupil_apriltags")


class Recorder:
    """Forwards to the real libc and notes which destroy functions are called, in order."""

    def __init__(self, libc: Any, calls: list[str]) -> None:
        self._libc = libc
        self._calls = calls

    def __getattr__(self, name: str) -> Any:
        fn = getattr(self._libc, name)
        if not name.endswith("_destroy"):
            return fn
        calls = self._calls

        class Call:
            restype = None

            def __call__(self, *args: Any) -> Any:
                calls.append(name)
                fn.restype = None
                return fn(*args)

        return Call()


def test_the_detector_is_freed_before_its_tag_families() -> None:
    d = detector(families="tag36h11", nthreads=1)
    assert d is not None
    assert d.detect(np.full((60, 80), 128, np.uint8)) == []
    calls: list[str] = []
    d.libc = Recorder(d.libc, calls)
    d.__del__()
    assert calls == ["apriltag_detector_destroy", "tag36h11_destroy"]
    d.__del__()  # and only once, whatever the garbage collector does later
    assert calls == ["apriltag_detector_destroy", "tag36h11_destroy"]
