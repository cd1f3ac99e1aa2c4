"""``markerservo_detector`` on ROS 1: marker poses from a rospy image stream.

Run: ``markerservo ros1 detector _marker_size:=0.15 [name:=remap ...]``. The rospy shell
of ``markerservo.ros.detector_core.DetectorCore`` with the ROS 2 node's parameters
(``DetectorConfig``) and its main topics: ``markers/poses`` (PoseArray, every image, also
empty), ``markers/pose_<id>`` (PoseStamped, a topic per id) and ``markers/detections``
(std_msgs/String JSON). Not under ROS 1: TF, RViz markers, the annotated image,
diagnostics and the Nav2 toggle service (their message packages are not in the install).
"""

from __future__ import annotations

import json
import threading
import time
from typing import Any

from markerservo.errors import MarkerServoError
from markerservo.ros.detector_core import DetectorConfig, DetectorCore, DetectorOutput
from markerservo.ros.throttle import Throttle
from markerservo.ros1 import params
from markerservo.ros1._rospy import require_rospy
from markerservo.ros1.node import init_node

rospy = require_rospy()

from geometry_msgs.msg import PoseArray, PoseStamped  # noqa: E402
from sensor_msgs.msg import CameraInfo, CompressedImage, Image  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from markerservo.ros1 import convert  # noqa: E402

NODE_NAME = "markerservo_detector"
IMAGE_BUFFER = 1 << 24


class Ros1DetectorNode:
    def __init__(self, file_params: dict[str, Any]) -> None:
        values = {**file_params, **(rospy.get_param("~", {}) or {})}
        (cfg,), _groups, unknown = params.split(values, (DetectorConfig,))
        if unknown:
            rospy.logwarn(f"ignoring unknown parameter(s) {', '.join('~' + n for n in unknown)}")
        self.cfg: DetectorConfig = cfg
        for name, value in params.effective(cfg).items():
            rospy.set_param(f"~{name}", value)
        self.core = DetectorCore(cfg)
        self.lock = threading.Lock()
        self.throttle = Throttle(cfg.log_throttle_period)
        self.pub_poses = rospy.Publisher("markers/poses", PoseArray, queue_size=5)
        self.pub_json = rospy.Publisher("markers/detections", String, queue_size=5)
        self.pub_by_name: dict[str, Any] = {}
        img_type = CompressedImage if cfg.compressed else Image
        self.sub_image = rospy.Subscriber(
            cfg.resolved_image_topic(), img_type, self.on_image,
            queue_size=1, buff_size=IMAGE_BUFFER, tcp_nodelay=True,
        )  # fmt: skip
        if not self.core.fixed_camera:
            self.sub_info = rospy.Subscriber(
                cfg.resolved_camera_info_topic(), CameraInfo, self.on_camera_info, queue_size=1
            )
        rospy.loginfo(
            f"detector: sensor_msgs/{img_type.__name__} on {self.sub_image.resolved_name}, "
            f"dictionaries {', '.join(cfg.dictionaries)}; poses on {self.pub_poses.resolved_name}"
        )

    def _warn(self, text: str) -> None:
        msg = self.throttle.message(text, text, time.monotonic())
        if msg is not None:
            rospy.logwarn(msg)

    def on_camera_info(self, msg: CameraInfo) -> None:
        try:
            model = convert.camera_info_to_model(msg, self.cfg.use_rectified)
        except MarkerServoError as exc:
            self._warn(f"ignoring CameraInfo: {exc}")
            return
        with self.lock:
            if self.core.update_camera(model):
                rospy.loginfo(f"camera model: {model.width}x{model.height} fx={model.fx:.1f}")

    def on_image(self, msg: Image | CompressedImage) -> None:
        if not self.core.enabled:
            return
        with self.lock:
            try:
                image, color = convert.image_to_numpy(msg)
                out = self.core.process(
                    image, color, str(msg.header.frame_id),
                    convert.stamp_to_seconds(msg.header.stamp),
                )  # fmt: skip
                self.publish(out, msg.header)
            except MarkerServoError as exc:
                self._warn(f"skipping image: {exc}")
            except Exception as exc:  # a bug must not stop the robot's perception
                self._warn(f"internal error on an image: {type(exc).__name__}: {exc}")

    def publish(self, out: DetectorOutput, header: Any) -> None:
        self.pub_poses.publish(convert.pose_array(out.transforms, header))
        self.pub_json.publish(String(data=json.dumps(out.to_dict())))
        for pose, name in zip(out.poses, out.names, strict=True):
            pub = self.pub_by_name.get(name)
            if pub is None:
                suffix = name.removeprefix(self.cfg.marker_frame_prefix)
                pub = rospy.Publisher(f"markers/pose_{suffix}", PoseStamped, queue_size=5)
                self.pub_by_name[name] = pub
            pub.publish(convert.pose_stamped(pose.T_cam_marker, header))


def run(argv: list[str], params_file: str | None = None) -> int:
    file_params = params.load_params_file(params_file) if params_file else {}
    init_node(NODE_NAME, argv)
    Ros1DetectorNode(file_params)
    rospy.spin()
    return 0
