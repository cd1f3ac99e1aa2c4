"""The QoS profiles every markerservo node uses (one place, so the nodes agree).

- Camera input (Image, CompressedImage, CameraInfo): the sensor-data profile (best effort,
  keep last 5). A best-effort subscription matches both reliable and best-effort
  publishers, so any camera driver connects.
- Outputs the user looks at (annotated image, poses, markers): reliable, keep last few;
  a reliable publisher matches both reliable (RViz's default) and best-effort subscribers.
- Commands (cmd_vel) and the Nav2 dock pose: reliable, keep last 1 - only the newest
  command matters and a stale one must not be replayed after a hiccup.
"""

from __future__ import annotations

from typing import Any

from markerservo.ros._rclpy import require_ros


def sensor_qos() -> Any:
    """``rclpy.qos.qos_profile_sensor_data`` (best effort, volatile, keep last 5)."""
    require_ros()
    from rclpy.qos import qos_profile_sensor_data

    return qos_profile_sensor_data


def output_qos(depth: int = 5) -> Any:
    """Reliable, volatile, keep last ``depth``: for poses, visualisation and images."""
    require_ros()
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def command_qos() -> Any:
    """Reliable, keep last 1: for cmd_vel and detected_dock_pose."""
    return output_qos(depth=1)
