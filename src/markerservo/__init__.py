"""markerservo: marker-based visual servoing for mobile robots.

camera -> fiducial markers -> pose -> controller -> robot velocity, with the same
behaviour objects running in the embedded simulator, on ROS 2 and offline.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from markerservo.camera import CameraModel
    from markerservo.errors import MarkerServoError
    from markerservo.markers import Detection, Detector
    from markerservo.pose import MarkerPose, MarkerSizes, estimate_pose

__all__ = [
    "CameraModel",
    "Detection",
    "Detector",
    "MarkerPose",
    "MarkerServoError",
    "MarkerSizes",
    "estimate_pose",
]
__version__ = "0.1.0"

# Imported on first use (PEP 562), so that importing any markerservo module is cheap: the
# command's entry point (__main__.py) must take hold of Ctrl-C before OpenCV and NumPy load.
_HOME = {
    "CameraModel": "markerservo.camera",
    "Detection": "markerservo.markers",
    "Detector": "markerservo.markers",
    "MarkerPose": "markerservo.pose",
    "MarkerServoError": "markerservo.errors",
    "MarkerSizes": "markerservo.pose",
    "estimate_pose": "markerservo.pose",
}


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        raise AttributeError(f"module 'markerservo' has no attribute {name!r}")
    return getattr(importlib.import_module(_HOME[name]), name)
