"""``markerservo_sim``: the embedded simulator as a ROS 2 node, paced to real time.

Run: ``markerservo ros sim [--params-file F] [--ros-args -p scene:=chase ...]`` or
``python -m markerservo.ros.sim_node``. A wall timer steps ``World`` once per control
period (the primary camera's frame period); each step publishes the frames it delivered
(``camera/image_raw`` + ``camera/camera_info`` for the controlled robot's camera,
``<camera>/image_raw`` for the others), ``odom`` and, for tests and evaluation only,
``sim/truth``. ``cmd_vel`` drives the controlled robot; a command older than
``cmd_timeout`` counts as zero, so the robot is never driven by a stale command.

Stamps are ROS time: ``t0 + sim time``, with ``t0`` the clock at the first step. When a
step runs late (a slow machine) ``t0`` moves forward, so stamps stay close to the clock
and the servo's image-age check means what it says.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from markerservo.errors import MarkerServoError
from markerservo.ros._rclpy import missing_ros_error

try:
    from geometry_msgs.msg import Twist, TwistStamped
    from nav_msgs.msg import Odometry as OdometryMsg
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.node import Node
    from sensor_msgs.msg import CameraInfo, Image
    from std_msgs.msg import String
except ImportError as _exc:  # pragma: no cover - only without the ros extra
    raise missing_ros_error(_exc) from _exc

from markerservo.messages import Command, GripperAction, Odometry
from markerservo.pose import rot_z, se3
from markerservo.ros import convert, entry, params, qos
from markerservo.ros.sim_core import sim_step
from markerservo.ros.throttle import Throttle
from markerservo.ros.transport import use_large_image_profile
from markerservo.sim.sensing import profile_for, profile_named
from markerservo.sim.world import World

NODE_NAME = "markerservo_sim"


@dataclass(frozen=True)
class SimConfig:
    """Parameters of the ``markerservo_sim`` node (every field is a ROS parameter)."""

    scene: str = field(default="chase", metadata={"help": "built-in scene name or a YAML file"})
    seed: int = field(default=0, metadata={"help": "random seed (noise, odometry drift)"})
    profile: str = field(
        default="",
        metadata={"help": "sensing: realistic | ideal; empty = realistic for a built-in "
                  "scene, ideal for a scene file (docs/sensing.md)"},
    )  # fmt: skip
    robot: str = field(
        default="", metadata={"help": "the robot cmd_vel drives; empty = the scene's controlled"}
    )
    twist_stamped: bool = field(
        default=False, metadata={"help": "cmd_vel is TwistStamped instead of Twist"}
    )
    cmd_timeout: float = field(
        default=0.5, metadata={"help": "a command older than this (s) counts as zero"}
    )
    odom_frame: str = field(default="odom", metadata={"help": "Odometry header.frame_id"})
    base_frame: str = field(default="base_link", metadata={"help": "Odometry child_frame_id"})
    publish_images: bool = field(
        default=True,
        metadata={"help": "publish camera images (set false at run time to cut the stream)"},
    )
    publish_truth: bool = field(
        default=True, metadata={"help": "ground truth JSON on sim/truth (evaluation only)"}
    )
    # Frames are stamped at capture, and a servo refuses them past its max_image_age
    # (0.3 s): lag must not pile up on top of the camera's own latency (<= 0.15 s), so
    # stamps follow the clock once a step is 1.5 periods (at 30 Hz) late.
    max_lag: float = field(
        default=0.05, metadata={"help": "stamps are re-anchored when a step is this late (s)"}
    )

    def __post_init__(self) -> None:
        if not self.cmd_timeout > 0:
            raise MarkerServoError(f"cmd_timeout must be > 0 s, got {self.cmd_timeout}")
        if not self.max_lag > 0:
            raise MarkerServoError(f"max_lag must be > 0 s, got {self.max_lag}")
        if self.profile:
            profile_named(self.profile)  # an unknown name is a MarkerServoError


def odometry_msg(odom: Odometry, header: Any, child_frame_id: str) -> OdometryMsg:
    """Planar Odometry -> nav_msgs/Odometry (pose in odom, twist in base_link)."""
    msg = OdometryMsg()
    msg.header = header
    msg.child_frame_id = child_frame_id
    msg.pose.pose = convert.pose_to_msg(se3(rot_z(odom.theta), [odom.x, odom.y, 0.0]))
    msg.twist.twist.linear.x = float(odom.v)
    msg.twist.twist.linear.y = float(odom.vy)
    msg.twist.twist.angular.z = float(odom.w)
    return msg


class SimNode(Node):
    """World stepped by a wall timer; images, camera info, odometry and truth out."""

    def __init__(self, node_name: str = NODE_NAME, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.cfg = params.declare(self, SimConfig)
        profile = profile_for(self.cfg.profile or None, self.cfg.scene)
        self.world = World.from_scene(
            self.cfg.scene, seed=self.cfg.seed, realtime=False, profile=profile
        )
        main_camera = self.world.primary_camera
        if self.cfg.robot and self.cfg.robot != self.world.controlled:
            self.world.robot(self.cfg.robot)  # an unknown name is a MarkerServoError
            self.world.controlled = self.cfg.robot
            onboard = [n for n, c in self.world.cameras.items() if c.robot == self.cfg.robot]
            main_camera = onboard[0] if onboard else main_camera
        self.main_camera = main_camera  # published as camera/image_raw
        self.publish_images = self.cfg.publish_images
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.throttle = Throttle(5.0)

        sensor = qos.sensor_qos()
        self.pub_image: dict[str, Any] = {}
        self.pub_info: dict[str, Any] = {}
        self.info_msgs: dict[str, CameraInfo] = {}
        for name in self.world.cameras:
            base = "camera" if name == self.main_camera else name
            self.pub_image[name] = self.create_publisher(Image, f"{base}/image_raw", sensor)
            self.pub_info[name] = self.create_publisher(CameraInfo, f"{base}/camera_info", sensor)
            # what the camera's calibration file says (the belief), not the renderer's truth
            self.info_msgs[name] = convert.model_to_camera_info(self.world.belief.models[name])
        self.pub_odom = self.create_publisher(OdometryMsg, "odom", sensor)
        self.pub_truth = self.create_publisher(String, "sim/truth", qos.output_qos())
        cmd_type = TwistStamped if self.cfg.twist_stamped else Twist
        self.sub_cmd = self.create_subscription(
            cmd_type, "cmd_vel", self.on_cmd_vel, qos.command_qos()
        )
        self.sub_gripper = self.create_subscription(
            String, "gripper_command", self.on_gripper, qos.command_qos()
        )
        self.command = Command.stop()
        self.command_rx = -math.inf  # monotonic time of the last command
        self.gripper: GripperAction | None = None
        self.t0: float | None = None
        self.timer = self.create_timer(self.world.dt, self.on_step)
        self.get_logger().info(
            f"scene {self.cfg.scene!r} seed {self.cfg.seed}: driving "
            f"{self.world.controlled!r} from {self.sub_cmd.topic_name} "
            f"({cmd_type.__name__}); cameras "
            + ", ".join(p.topic_name for p in self.pub_image.values())
            + f" at {1 / self.world.dt:g} Hz"
        )

    def _on_set_parameters(self, changes: list[Any]) -> SetParametersResult:
        for p in changes:
            if p.name == "publish_images":
                self.publish_images = bool(p.value)
                self.get_logger().info(f"camera images {'on' if p.value else 'off'}")
        return SetParametersResult(successful=True)

    def on_cmd_vel(self, msg: Twist | TwistStamped) -> None:
        try:
            cmd = convert.twist_to_command(msg.twist if isinstance(msg, TwistStamped) else msg)
        except MarkerServoError as exc:
            self._warn(f"ignoring cmd_vel: {exc}")
            return
        self.command, self.command_rx = cmd, time.monotonic()

    def on_gripper(self, msg: String) -> None:
        action = str(msg.data).strip().lower()
        if action in ("open", "close"):
            self.gripper = action  # type: ignore[assignment]
        else:
            self._warn(f"gripper_command must be 'open' or 'close', got {msg.data!r}")

    def _warn(self, text: str, key: str | None = None) -> None:
        out = self.throttle.message(key or text, text, time.monotonic())
        if out is not None:
            self.get_logger().warning(out)

    def _now_s(self) -> float:
        return float(self.get_clock().now().nanoseconds) * 1e-9

    def current_command(self) -> Command:
        """The latest cmd_vel while fresh, else zero; a pending gripper request rides along."""
        fresh = time.monotonic() - self.command_rx <= self.cfg.cmd_timeout
        cmd = self.command if fresh else Command.stop()
        if self.gripper is not None:
            cmd = cmd.with_gripper(self.gripper)
            self.gripper = None
        return cmd

    def on_step(self) -> None:
        try:
            self._step()
        except Exception as exc:  # a timer callback that raises would stop the spin
            self._warn(f"sim step failed: {type(exc).__name__}: {exc}")

    def _step(self) -> None:
        out = sim_step(self.world, self.current_command(), self.t0, self._now_s, self.cfg.max_lag,
                       self.publish_images, self.cfg.publish_truth)  # fmt: skip
        self.t0 = out.t0
        if out.warning:
            self._warn(out.warning, key="lag")
        for name, img, stamp in out.images:
            header = convert.make_header(f"{name}_optical_frame", stamp)
            info = self.info_msgs[name]
            info.header = header
            self.pub_image[name].publish(convert.numpy_to_image(img, "bgr8", header))
            self.pub_info[name].publish(info)
        odom_header = convert.make_header(self.cfg.odom_frame, out.odom_stamp)
        self.pub_odom.publish(odometry_msg(out.odometry, odom_header, self.cfg.base_frame))
        if out.truth is not None:
            self.pub_truth.publish(String(data=out.truth))


def run(argv: Sequence[str] | None = None, params_file: str | None = None) -> int:
    """Init rclpy with ``argv`` (ROS arguments), spin the simulator until Ctrl-C."""
    args = params.ros_args(list(sys.argv[1:] if argv is None else argv), params_file)
    use_large_image_profile()  # before rclpy.init creates the DDS participant
    return entry.spin_node(NODE_NAME, args, SimNode)


def usage() -> str:
    return entry.usage_text(
        SimConfig,
        NODE_NAME,
        "python -m markerservo.ros.sim_node [--params-file F] [--ros-args ...]",
    )


def main(argv: Sequence[str] | None = None) -> int:
    args, _head, wants_help = entry.split_help(argv)
    if wants_help:
        print(usage())
        return 0
    return entry.run_main(lambda: run(args))


if __name__ == "__main__":
    sys.exit(main())
