"""markerservo: marker-based visual servoing for mobile robots.

camera -> fiducial markers -> pose -> controller -> robot velocity, with the same
behaviour objects running in the embedded simulator, on ROS 2 and offline.
"""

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
