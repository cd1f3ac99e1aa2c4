"""AprilTag 3 (pupil-apriltags) as a reference detector, safe to create more than once.

pupil-apriltags 1.0.4 frees the tag families *before* the detector in ``Detector.__del__``;
the C library then touches the freed families and the process aborts at random, typically
when a second detector is collected (pupil-labs/apriltags PR #65, still open). The subclass
frees them in the order AprilTag's own example does: the detector first, then the families.
"""

from __future__ import annotations

from typing import Any


def detector(families: str = "tag36h11", **kwargs: Any) -> Any | None:
    """A pupil-apriltags Detector that is destroyed safely, or None if it is not installed."""
    try:
        import pupil_apriltags
    except ImportError:
        return None

    class SafeDetector(pupil_apriltags.Detector):
        def __del__(self) -> None:
            ptr = getattr(self, "tag_detector_ptr", None)
            if ptr is None:
                return
            self.tag_detector_ptr = None
            self.libc.apriltag_detector_destroy.restype = None
            self.libc.apriltag_detector_destroy(ptr)
            families: dict[str, Any] = dict(self.tag_families)
            self.tag_families.clear()
            for family, tf in families.items():
                destroy = getattr(self.libc, f"{family}_destroy", None)
                if destroy is not None:
                    destroy.restype = None
                    destroy(tf)

    return SafeDetector(families=families, **kwargs)
