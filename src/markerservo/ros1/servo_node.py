"""``markerservo_servo`` on ROS 1: a behaviour on a rospy image stream, velocity commands out.

Run: ``markerservo ros1 servo chase [_param:=value ...] [name:=remap ...]``. The rospy
shell of ``markerservo.ros.servo_core.ServoCore`` (the ROS 2 node's core: ServoLoop,
behaviour, Limiter, watchdog), so nothing here decides how the robot moves. It converts
messages, publishes ``cmd_vel`` (Twist, or TwistStamped with ``~twist_stamped``),
``servo/state`` (JSON), ``gripper_command`` and, with ``~estimated_pose_topic``, the robot's
measured pose as seed 002's estimator did. rospy runs each subscription and timer in its
own thread; one lock makes the core see one input at a time and keeps "compute, publish"
atomic, so the zero command published on shutdown is the last one on the wire.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import threading
import time
import warnings
from typing import Any

from markerservo.behaviors import BEHAVIORS, make_behavior
from markerservo.errors import MarkerServoError
from markerservo.messages import Command
from markerservo.ros.servo_core import ServoConfig, ServoCore, ServoStep
from markerservo.ros.throttle import Throttle
from markerservo.ros1 import params
from markerservo.ros1._rospy import require_rospy
from markerservo.ros1.config import Ros1Options
from markerservo.ros1.node import init_node

rospy = require_rospy()

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry as OdometryMsg  # noqa: E402
from sensor_msgs.msg import CameraInfo, CompressedImage, Image  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from markerservo.ros1 import convert  # noqa: E402

NODE_NAME = "markerservo_servo"
BEHAVIOR_PREFIX = "behavior_params"
IMAGE_BUFFER = 1 << 24  # rospy's 64 kB default makes a 921 kB image wait for several reads


class Ros1ServoNode:
    """Thin rospy shell around ServoCore; never dies on a bad frame, always stops the robot."""

    def __init__(self, behavior: str | None, file_params: dict[str, Any]) -> None:
        values = {**file_params, **(rospy.get_param("~", {}) or {})}
        if behavior is not None:
            values["behavior"] = behavior
        (cfg, opts), groups, unknown = params.split(
            values, (ServoConfig, Ros1Options), nested=(BEHAVIOR_PREFIX,)
        )
        self.cfg: ServoConfig = cfg
        self.opts: Ros1Options = opts
        if unknown:
            rospy.logwarn(f"ignoring unknown parameter(s) {', '.join('~' + n for n in unknown)}")
        if cfg.gripper_action:
            raise MarkerServoError(
                "~gripper_action needs ROS 2 (robomaster_msgs' GripperControl action); under "
                "ROS 1 the servo publishes open/close on ~gripper_topic (std_msgs/String)"
            )
        self.behavior_params = self._behavior_params(cfg.behavior, groups[BEHAVIOR_PREFIX])
        for name, value in {**params.effective(cfg), **params.effective(opts)}.items():
            rospy.set_param(f"~{name}", value)  # rosparam get shows what the node runs with
        self.lock = threading.Lock()
        self.core = ServoCore(cfg, self.behavior_params, start=rospy.get_time())
        self.throttle = Throttle(cfg.log_throttle_period)
        self._last_state: tuple[str, str | None] | None = None
        self._last_pose: Any = None

        cmd_type = TwistStamped if cfg.twist_stamped else Twist
        # queue_size=None: publish() writes to the socket before it returns, so the shutdown
        # stop is on the wire before rospy closes the connections (rospy warns about every
        # synchronous publisher; here it is the point).
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SyntaxWarning)
            self.pub_cmd = rospy.Publisher(
                cfg.cmd_vel_topic, cmd_type, queue_size=None, tcp_nodelay=True
            )
            # latched: the behaviour asks once per change (open at the start), and a gripper
            # node that connects after that ask must still get it
            self.pub_gripper = rospy.Publisher(
                cfg.gripper_topic, String, queue_size=None, latch=True
            )
        self.pub_state = rospy.Publisher(cfg.state_topic, String, queue_size=5)
        self.pub_pose = (
            rospy.Publisher(opts.estimated_pose_topic, PoseStamped, queue_size=1)
            if opts.estimated_pose_topic
            else None
        )
        img_type = CompressedImage if cfg.compressed else Image
        self.sub_image = rospy.Subscriber(
            cfg.resolved_image_topic(), img_type, self.on_image,
            queue_size=1, buff_size=IMAGE_BUFFER, tcp_nodelay=True,
        )  # fmt: skip
        self.sub_info = None
        if not self.core.fixed_camera:
            self.sub_info = rospy.Subscriber(
                cfg.resolved_camera_info_topic(), CameraInfo, self.on_camera_info, queue_size=1
            )
            self.core.camera_info_name = self.sub_info.resolved_name
        self.sub_odom = rospy.Subscriber(cfg.odom_topic, OdometryMsg, self.on_odom, queue_size=1)
        rospy.on_shutdown(self.stop_robot)
        self.watchdog = rospy.Timer(rospy.Duration(cfg.watchdog_period), self.on_watchdog)
        self.state_timer = rospy.Timer(rospy.Duration(cfg.state_period), self.on_state_timer)
        calib = cfg.camera_file or f"sensor_msgs/CameraInfo on {self.core.camera_info_name}"
        rospy.loginfo(
            f"servo '{self.core.behavior.name}' ({cfg.robot_type} limits), calibration {calib}; "
            f"in: sensor_msgs/{img_type.__name__} on {self.sub_image.resolved_name}; out: "
            f"geometry_msgs/{cmd_type.__name__} on {self.pub_cmd.resolved_name}, state on "
            f"{self.pub_state.resolved_name}"
            + (f", estimated pose on {self.pub_pose.resolved_name}" if self.pub_pose else "")
            + f"; watchdog {cfg.image_timeout:g} s without images, "
            f"{self.core.lost_target_timeout:.1f} s without target; TF not published (ROS 1)"
        )

    def _behavior_params(self, name: str, given: dict[str, Any]) -> dict[str, Any]:
        """``~behavior_params/<field>``: checked against the behaviour's dataclass."""
        if name.strip().lower().replace("_", "-") not in BEHAVIORS:
            raise MarkerServoError(
                f"unknown behaviour {name!r}; choose one of {', '.join(sorted(BEHAVIORS))}"
            )
        bhv = make_behavior(name)
        valid = {f.name for f in dataclasses.fields(bhv.params)}
        if unknown := sorted(set(given) - valid):
            raise MarkerServoError(
                f"behaviour {bhv.name!r} has no parameter(s) {', '.join(unknown)} (given as "
                f"~{BEHAVIOR_PREFIX}/<name>); valid: {', '.join(sorted(valid))}"
            )
        out = {k: tuple(v) if isinstance(v, list) else v for k, v in given.items()}
        make_behavior(name, **out)  # a bad value stops the node at start, in one line
        return out

    # --- logging ------------------------------------------------------------------------
    def _warn(self, text: str, key: str = "") -> None:
        """Once per cause, then at most every log_throttle_period (with a repeat count);
        ``key`` names the cause when the text varies (an image's age)."""
        msg = self.throttle.message(key or text, text, time.monotonic())
        if msg is not None:
            rospy.logwarn(msg)

    # --- callbacks (each in its own rospy thread) ---------------------------------------
    def on_camera_info(self, msg: CameraInfo) -> None:
        try:
            model = convert.camera_info_to_model(msg, self.cfg.use_rectified)
        except MarkerServoError as exc:
            self._warn(f"ignoring CameraInfo: {exc}")
            return
        with self.lock:
            first = self.core.camera is None
            if self.core.update_camera(model):
                rospy.loginfo(
                    f"{'camera model' if first else 'camera model changed'}: "
                    f"{model.width}x{model.height} fx={model.fx:.1f} fy={model.fy:.1f}"
                )

    def on_odom(self, msg: OdometryMsg) -> None:
        try:
            odom = convert.odometry_from_msg(msg)
        except MarkerServoError as exc:
            self._warn(f"ignoring odometry: {exc}")
            return
        with self.lock:
            self.core.update_odometry(odom)

    def on_image(self, msg: Image | CompressedImage) -> None:
        stamp = convert.stamp_to_seconds(msg.header.stamp)
        with self.lock:
            now = rospy.get_time()
            try:
                image, color = convert.image_to_numpy(msg)
                step = self.core.on_image(image, color, stamp, now)
            except MarkerServoError as exc:
                self._warn(f"skipping image: {exc}")
                return
            except Exception as exc:  # a bug must not leave the robot driving: stop it
                self._warn(f"internal error on an image: {type(exc).__name__}: {exc}")
                step = self.core.stop("internal", f"{type(exc).__name__}: {exc}", now)
            for note in self.core.notes:
                rospy.logwarn(note)
            self.core.notes.clear()
            if step.error is not None:
                self._warn(f"not acting on an image: {step.error}", key=step.error_kind)
            self.publish_step(step, msg.header.stamp if step.stamp == stamp else None)
            if step.error is None:
                self.publish_pose(msg.header.stamp)

    def on_watchdog(self, _event: Any) -> None:
        with self.lock:
            try:
                step = self.core.tick(rospy.get_time())
                if step is not None:
                    rospy.logwarn(f"stopping the robot: {step.reason}")
                    self.publish_step(step)
            except Exception as exc:  # keep the timer alive
                self._warn(f"watchdog failed: {type(exc).__name__}: {exc}")

    def on_state_timer(self, _event: Any) -> None:
        with self.lock:
            self.publish_state()

    # --- output (called with the lock held) ---------------------------------------------
    def publish_command(self, cmd: Command, stamp: Any) -> None:
        twist = convert.command_to_twist(cmd)  # refuses a non-finite command
        if self.cfg.twist_stamped:
            out = TwistStamped(header=convert.make_header(self.cfg.cmd_frame_id, stamp))
            out.twist = twist
            self.pub_cmd.publish(out)
        else:
            self.pub_cmd.publish(twist)
        if cmd.gripper is not None:
            self.pub_gripper.publish(String(data=cmd.gripper))

    def publish_step(self, step: ServoStep, stamp: Any = None) -> None:
        if step.command is not None:
            t = stamp if stamp is not None else convert.seconds_to_stamp(max(step.stamp, 0.0))
            try:
                self.publish_command(step.command, t)
            except MarkerServoError as exc:  # never reached through the Limiter; say so
                self._warn(str(exc))
                self.publish_command(Command.stop(), t)
        key = (self.core.behavior.state, self.core.watchdog)
        if key != self._last_state:
            self._last_state = key
            self.publish_state()

    def publish_pose(self, stamp: Any) -> None:
        """Seed 002's /estimated_pose: the robot's floor pose measured on this image."""
        pose = getattr(self.core.behavior, "robot_pose", None)
        if self.pub_pose is None or pose is None or pose is self._last_pose:
            return
        self._last_pose = pose
        try:
            T = convert.planar_pose(pose.x, pose.y, pose.theta)
            header = convert.make_header(self.opts.estimated_pose_frame, stamp)
            self.pub_pose.publish(convert.pose_stamped(T, header))
        except MarkerServoError as exc:  # a NaN pose is never published
            self._warn(f"not publishing the estimated pose: {exc}")

    def publish_state(self) -> None:
        with contextlib.suppress(rospy.ROSException):  # shutting down: the topic is closed
            self.pub_state.publish(String(data=json.dumps(self.core.state(rospy.get_time()))))

    def stop_robot(self) -> None:
        """rospy.on_shutdown: the zero command, before rospy closes the connections."""
        with self.lock:
            step = self.core.shutdown(rospy.get_time())
            self.publish_step(step)
            rospy.loginfo("stopped the robot: zero velocity published on shutdown")


def run(argv: list[str], params_file: str | None = None, behavior: str | None = None) -> int:
    """Start the node (``argv``: ROS 1 ``name:=value`` arguments) and spin until SIGINT or
    SIGTERM; rospy's handlers run the shutdown hook that stops the robot."""
    file_params = params.load_params_file(params_file) if params_file else {}
    init_node(NODE_NAME, argv)
    Ros1ServoNode(behavior, file_params)
    rospy.spin()
    return 0
