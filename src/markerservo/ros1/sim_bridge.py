"""``markerservo_sim`` on ROS 1: the embedded simulator over rospy, paced to real time.

Run: ``markerservo ros1 sim _scene:=overhead_arena``. The same bridge as the ROS 2 sim node
(``markerservo.ros.sim_node``): a rospy.Timer steps ``World`` once per control period and
publishes each delivered frame (``camera/image_raw`` + ``camera/camera_info`` for the
controlled robot's camera, or a fixed camera's; ``<camera>/image_raw`` for the others),
``odom`` and, for tests and evaluation only, ``sim/truth`` (JSON). ``cmd_vel`` drives the
controlled robot; a command older than ``~cmd_timeout`` counts as zero. Stamps are ROS time
``t0 + sim time``, ``t0`` moved forward when a step is more than ``~max_lag`` late.
``~publish_images`` is read again every 0.2 s (``rosparam set`` cuts the camera stream, as
ROS 2's ``ros2 param set`` does).
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

from markerservo.errors import MarkerServoError
from markerservo.messages import Command, GripperAction
from markerservo.ros.sim_core import sim_step
from markerservo.ros.throttle import Throttle
from markerservo.ros1 import params
from markerservo.ros1._rospy import require_rospy
from markerservo.ros1.config import SimConfig
from markerservo.ros1.node import init_node
from markerservo.sim.sensing import profile_for
from markerservo.sim.world import World

rospy = require_rospy()

from geometry_msgs.msg import Twist, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry as OdometryMsg  # noqa: E402
from sensor_msgs.msg import CameraInfo, Image  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from markerservo.ros1 import convert  # noqa: E402

NODE_NAME = "markerservo_sim"
PARAM_POLL_S = 0.2


class Ros1SimNode:
    """World stepped by a rospy.Timer; images, camera info, odometry and truth out."""

    def __init__(self, file_params: dict[str, Any]) -> None:
        values = {**file_params, **(rospy.get_param("~", {}) or {})}
        (cfg,), _groups, unknown = params.split(values, (SimConfig,))
        if unknown:
            rospy.logwarn(f"ignoring unknown parameter(s) {', '.join('~' + n for n in unknown)}")
        self.cfg: SimConfig = cfg
        for name, value in params.effective(cfg).items():
            rospy.set_param(f"~{name}", value)
        profile = profile_for(cfg.profile or None, cfg.scene)
        self.world = World.from_scene(cfg.scene, seed=cfg.seed, realtime=False, profile=profile)
        main_camera = self.world.primary_camera
        if cfg.robot and cfg.robot != self.world.controlled:
            self.world.robot(cfg.robot)  # an unknown name is a MarkerServoError
            self.world.controlled = cfg.robot
            onboard = [n for n, c in self.world.cameras.items() if c.robot == cfg.robot]
            main_camera = onboard[0] if onboard else main_camera
        self.main_camera = main_camera
        self.publish_images = cfg.publish_images
        self.throttle = Throttle(5.0)
        self.lock = threading.Lock()
        self.pub_image: dict[str, Any] = {}
        self.pub_info: dict[str, Any] = {}
        self.info_msgs: dict[str, CameraInfo] = {}
        for name in self.world.cameras:
            base = "camera" if name == self.main_camera else name
            # queue_size=1: a slow subscriber gets the newest frame, never a backlog
            self.pub_image[name] = rospy.Publisher(f"{base}/image_raw", Image, queue_size=1)
            self.pub_info[name] = rospy.Publisher(f"{base}/camera_info", CameraInfo, queue_size=1)
            # what the calibration file says (the belief), not the renderer's truth
            self.info_msgs[name] = convert.model_to_camera_info(self.world.belief.models[name])
        self.pub_odom = rospy.Publisher("odom", OdometryMsg, queue_size=5)
        self.pub_truth = rospy.Publisher("sim/truth", String, queue_size=5)
        cmd_type = TwistStamped if cfg.twist_stamped else Twist
        self.sub_cmd = rospy.Subscriber(
            "cmd_vel", cmd_type, self.on_cmd_vel, queue_size=1, tcp_nodelay=True
        )
        self.sub_gripper = rospy.Subscriber("gripper_command", String, self.on_gripper, queue_size=5)
        self.command = Command.stop()
        self.command_rx = -math.inf
        self.gripper: GripperAction | None = None
        self.t0: float | None = None
        self.timer = rospy.Timer(rospy.Duration(self.world.dt), self.on_step)
        self.poll = rospy.Timer(rospy.Duration(PARAM_POLL_S), self.on_poll)
        rospy.loginfo(
            f"scene {cfg.scene!r} seed {cfg.seed}: driving {self.world.controlled!r} from "
            f"{self.sub_cmd.resolved_name} ({cmd_type.__name__}); cameras "
            + ", ".join(p.resolved_name for p in self.pub_image.values())
            + f" at {1 / self.world.dt:g} Hz"
        )

    def _warn(self, text: str, key: str | None = None) -> None:
        out = self.throttle.message(key or text, text, time.monotonic())
        if out is not None:
            rospy.logwarn(out)

    def on_cmd_vel(self, msg: Twist | TwistStamped) -> None:
        try:
            cmd = convert.twist_to_command(msg.twist if isinstance(msg, TwistStamped) else msg)
        except MarkerServoError as exc:
            self._warn(f"ignoring cmd_vel: {exc}")
            return
        with self.lock:
            self.command, self.command_rx = cmd, time.monotonic()

    def on_gripper(self, msg: String) -> None:
        action = str(msg.data).strip().lower()
        if action in ("open", "close"):
            with self.lock:
                self.gripper = action  # type: ignore[assignment]
        else:
            self._warn(f"gripper_command must be 'open' or 'close', got {msg.data!r}")

    def on_poll(self, _event: Any) -> None:
        try:
            on = bool(rospy.get_param("~publish_images", True))
        except (KeyError, OSError, rospy.ROSException):
            return
        if on != self.publish_images:
            self.publish_images = on
            rospy.loginfo(f"camera images {'on' if on else 'off'}")

    def current_command(self) -> Command:
        with self.lock:
            fresh = time.monotonic() - self.command_rx <= self.cfg.cmd_timeout
            cmd = self.command if fresh else Command.stop()
            if self.gripper is not None:
                cmd, self.gripper = cmd.with_gripper(self.gripper), None
        return cmd

    def on_step(self, _event: Any) -> None:
        try:
            self._step()
        except rospy.ROSException:
            pass  # shutting down
        except Exception as exc:  # keep the timer alive
            self._warn(f"sim step failed: {type(exc).__name__}: {exc}")

    def _step(self) -> None:
        out = sim_step(self.world, self.current_command(), self.t0, rospy.get_time, self.cfg.max_lag,
                       self.publish_images, self.cfg.publish_truth)  # fmt: skip
        self.t0 = out.t0
        if out.warning:
            self._warn(out.warning, key="lag")
        for name, img, stamp in out.images:
            header = convert.make_header(f"{name}_optical_frame", stamp)
            info = self.info_msgs[name]
            info.header = header
            self.pub_image[name].publish(convert.numpy_to_image(img, header))
            self.pub_info[name].publish(info)
        odom_header = convert.make_header(self.cfg.odom_frame, out.odom_stamp)
        self.pub_odom.publish(convert.odometry_msg(out.odometry, odom_header, self.cfg.base_frame))
        if out.truth is not None:
            self.pub_truth.publish(String(data=out.truth))


def run(argv: list[str], params_file: str | None = None) -> int:
    file_params = params.load_params_file(params_file) if params_file else {}
    init_node(NODE_NAME, argv)
    Ros1SimNode(file_params)
    rospy.spin()
    return 0
