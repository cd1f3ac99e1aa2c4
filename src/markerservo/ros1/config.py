"""The ROS 1 nodes' parameters that the ROS 2 shells' dataclasses do not have (pure: no rospy).

The servo takes ``ServoConfig`` (``markerservo.ros.servo_core``) plus ``Ros1Options``, the
detector ``DetectorConfig``; the sim's ``SimConfig`` is repeated here because the ROS 2 one
lives in a module that imports rclpy and ROS 2's messages, which cannot share a process with
ROS 1's. ``markerservo ros1 params NODE`` lists them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from markerservo.errors import MarkerServoError
from markerservo.sim.sensing import profile_named

# ServoConfig fields that need ROS 2 only packages (tf2_msgs, robomaster_msgs): accepted and
# listed, but the ROS 1 servo publishes no TF and refuses gripper_action.
ROS2_ONLY = frozenset(
    {"gripper_action", "gripper_power", "publish_tf", "publish_camera_tf", "base_frame",
     "camera_frame", "marker_frame_prefix"}
)  # fmt: skip


@dataclass(frozen=True)
class Ros1Options:
    """Parameters the ROS 1 node adds to ``ServoConfig``."""

    estimated_pose_topic: str = field(
        default="",
        metadata={
            "help": "publish the robot's measured floor pose (geometry_msgs/PoseStamped) here, "
            "as seed 002's estimator published /estimated_pose; fixed-camera behaviours "
            "(overhead-nav); empty: off"
        },
    )
    estimated_pose_frame: str = field(
        default="map",
        metadata={"help": "frame_id of estimated_pose: the overhead camera's floor frame"},
    )


@dataclass(frozen=True)
class SimConfig:
    """The ROS 2 sim node's parameters (``markerservo.ros.sim_node.SimConfig``), as ``~name``."""

    scene: str = field(default="chase", metadata={"help": "built-in scene name or a YAML file"})
    seed: int = field(default=0, metadata={"help": "random seed (noise, odometry drift)"})
    profile: str = field(
        default="", metadata={"help": "sensing: realistic | ideal; empty = the scene's default"}
    )
    robot: str = field(default="", metadata={"help": "the robot cmd_vel drives"})
    twist_stamped: bool = field(default=False, metadata={"help": "cmd_vel is TwistStamped"})
    cmd_timeout: float = field(default=0.5, metadata={"help": "older commands count as zero (s)"})
    odom_frame: str = field(default="odom", metadata={"help": "Odometry header.frame_id"})
    base_frame: str = field(default="base_link", metadata={"help": "Odometry child_frame_id"})
    publish_images: bool = field(default=True, metadata={"help": "publish camera images"})
    publish_truth: bool = field(default=True, metadata={"help": "ground truth on sim/truth"})
    max_lag: float = field(default=0.05, metadata={"help": "re-anchor stamps this late (s)"})

    def __post_init__(self) -> None:
        if not self.cmd_timeout > 0:
            raise MarkerServoError(f"cmd_timeout must be > 0 s, got {self.cmd_timeout}")
        if not self.max_lag > 0:
            raise MarkerServoError(f"max_lag must be > 0 s, got {self.max_lag}")
        if self.profile:
            profile_named(self.profile)
