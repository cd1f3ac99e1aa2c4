"""AprilTag 3 (pupil-apriltags) as a reference detector, safe to create more than once.

The safe destructor lives in the core (``markerservo.apriltag3.SafeDetector``, see there
why pupil-apriltags 1.0.4 needs it); this is the benches' call with pupil-apriltags' own
arguments and defaults, so that the reference stays "AprilTag 3 as one calls it".
"""

from __future__ import annotations

from typing import Any

from markerservo.apriltag3 import safe_detector_class
from markerservo.errors import MarkerServoError


def detector(families: str = "tag36h11", **kwargs: Any) -> Any | None:
    """A pupil-apriltags Detector that is destroyed safely, or None if it is not installed."""
    try:
        cls = safe_detector_class()
    except MarkerServoError:
        return None
    return cls(families=families, **kwargs)
