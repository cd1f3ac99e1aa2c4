"""A rospy test node in its own process: what the tests see and send over TCPROS.

ROS 1's message packages have the names of the ROS 2 wheels' (``sensor_msgs``, ...), so
they cannot share the pytest process (which may have imported ROS 2's); this script is
the tests' hands and eyes instead. It prints one JSON line per received message on
stdout (``{"topic", "rx", "msg"}``; ``rx`` is its wall-clock arrival) and takes one JSON
command per line on stdin (``{"op": "image", "kind": "good" | "bad_encoding" | ...}``),
answering each with ``{"done": op}``. Started by ``tests/ros1/helpers.Probe``.

    python tests/ros1/probe.py --sub /cmd_vel:Twist --sub /sim/truth:String
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from markerservo.ros1._rospy import require_rospy  # noqa: E402

rospy = require_rospy()

from geometry_msgs.msg import PoseArray, PoseStamped, Twist, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from markerservo.ros1 import convert  # noqa: E402

TYPES: dict[str, Any] = {
    "Twist": Twist, "TwistStamped": TwistStamped, "String": String,
    "PoseStamped": PoseStamped, "PoseArray": PoseArray, "Odometry": Odometry,
}  # fmt: skip
OUT = threading.Lock()


def emit(obj: dict[str, Any]) -> None:
    with OUT:
        sys.stdout.write(json.dumps(obj) + "\n")
        sys.stdout.flush()


def as_dict(msg: Any) -> Any:
    if isinstance(msg, String):
        try:
            return json.loads(msg.data)
        except ValueError:
            return msg.data
    if isinstance(msg, TwistStamped):
        t = msg.twist
        return {"v": t.linear.x, "vy": t.linear.y, "w": t.angular.z,
                "stamp": convert.stamp_to_seconds(msg.header.stamp)}  # fmt: skip
    if isinstance(msg, Twist):
        return {"v": msg.linear.x, "vy": msg.linear.y, "w": msg.angular.z}
    if isinstance(msg, PoseStamped):
        p, q = msg.pose.position, msg.pose.orientation
        return {"frame": msg.header.frame_id, "stamp": convert.stamp_to_seconds(msg.header.stamp),
                "x": p.x, "y": p.y, "z": p.z,
                "yaw": math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y**2 + q.z**2))}  # fmt: skip
    if isinstance(msg, PoseArray):
        return {"frame": msg.header.frame_id, "stamp": convert.stamp_to_seconds(msg.header.stamp),
                "positions": [[p.position.x, p.position.y, p.position.z] for p in msg.poses]}  # fmt: skip
    return str(msg)


class Publisher:
    """Camera images (a rendered marker 1 m ahead, or malformed ones) and CameraInfo."""

    def __init__(self) -> None:
        sys.path.insert(0, str(ROOT / "tests"))
        import cv2
        from synthetic import Placed, pose_facing, render, test_camera

        self.cam = test_camera()
        gray = render([Placed("DICT_5X5_250", 0, 0.10, pose_facing(0.0, 0.0, 1.0))], self.cam)
        self.bgr = cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)
        self.img = rospy.Publisher("/camera/image_raw", Image, queue_size=5)
        self.info = rospy.Publisher("/camera/camera_info", CameraInfo, queue_size=5)
        self.odom = rospy.Publisher("/odom", Odometry, queue_size=5)

    def send(self, kind: str, age: float = 0.0) -> None:
        header = convert.make_header("camera_optical_frame", rospy.get_time() - age)
        info = convert.model_to_camera_info(self.cam, header)
        if kind == "nan_info":
            info.K = [math.nan] * 9
        if kind != "no_info":
            self.info.publish(info)
        msg = convert.numpy_to_image(self.bgr, header)
        if kind == "bad_encoding":
            msg.encoding = "yuv422_weird"
        elif kind == "truncated":
            msg.data = msg.data[: len(msg.data) // 2]
        elif kind == "short_step":
            msg.step = 10
        elif kind == "nan_odom":
            odom = Odometry(header=header)
            odom.pose.pose.orientation.w = 1.0
            odom.twist.twist.linear.x = math.nan
            self.odom.publish(odom)
        self.img.publish(msg)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sub", action="append", default=[], help="TOPIC:Type")
    ap.add_argument("--camera", action="store_true", help="publish camera images on command")
    args = ap.parse_args()
    rospy.init_node("probe", anonymous=True, disable_signals=True)
    subs = []
    for spec in args.sub:
        topic, tname = spec.rsplit(":", 1)

        def cb(msg: Any, topic: str = topic) -> None:
            emit({"topic": topic, "rx": time.time(), "msg": as_dict(msg)})

        subs.append(rospy.Subscriber(topic, TYPES[tname], cb, queue_size=50, tcp_nodelay=True))
    pub = Publisher() if args.camera else None
    emit({"ready": True})
    for line in sys.stdin:  # EOF (the test closed stdin) ends the probe
        cmd = json.loads(line)
        if cmd.get("op") == "image" and pub is not None:
            pub.send(str(cmd.get("kind", "good")), float(cmd.get("age", 0.0)))
        emit({"done": cmd.get("op")})
    rospy.signal_shutdown("stdin closed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
