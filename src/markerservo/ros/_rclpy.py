"""Lazy access to rclpy: a missing ROS 2 install becomes one clear MarkerServoError.

The core library never imports rclpy (docs/design.md: no ROS imports in the core); only
``markerservo.ros.*`` does, and only through here or after ``require_ros()``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from markerservo.errors import MarkerServoError

INSTALL_HINT = (
    "install the ros extra: pip install 'markerservo[ros]' "
    "or source a ROS 2 install (e.g. source /opt/ros/jazzy/setup.bash)"
)


def missing_ros_error(exc: BaseException | None = None) -> MarkerServoError:
    """The error raised when rclpy or a message package cannot be imported."""
    detail = f" ({exc})" if exc is not None else ""
    return MarkerServoError(f"ROS 2 Python packages are not importable{detail}; {INSTALL_HINT}")


def require_ros() -> ModuleType:
    """Import and return rclpy, or raise MarkerServoError with the install hint."""
    try:
        return importlib.import_module("rclpy")
    except ImportError as exc:
        raise missing_ros_error(exc) from exc


def ros_available() -> bool:
    """True when rclpy imports (used by tests and the CLI to decide what to offer)."""
    try:
        importlib.import_module("rclpy")
    except ImportError:
        return False
    return True


def optional_module(name: str) -> ModuleType | None:
    """Import an optional ROS package (``tf2_ros``, ``diagnostic_msgs.msg``) or None."""
    try:
        return importlib.import_module(name)
    except ImportError:
        return None
