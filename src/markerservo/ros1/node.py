"""What every ROS 1 node shares: start-up against a running master, one-line errors."""

from __future__ import annotations

import signal
from collections.abc import Sequence

from markerservo.errors import MarkerServoError
from markerservo.ros1 import params
from markerservo.ros1._rospy import require_rospy


def init_node(name: str, argv: Sequence[str]) -> None:
    """Check the arguments, find the master, then ``rospy.init_node`` with them.

    rospy would wait for a missing master forever, printing a line a second; a node that
    cannot start says why once. rospy's SIGINT/SIGTERM handlers run the shutdown hooks (the
    servo's zero command); the CLI's own handlers are reset first, as rospy would chain to
    them and they raise inside rospy's.
    """
    args = params.check_args(argv)
    rospy = require_rospy()
    import rosgraph

    if not rosgraph.is_master_online():
        raise MarkerServoError(
            f"no ROS master at {rosgraph.get_master_uri()}: start roscore (or rosmaster "
            "--core), or point ROS_MASTER_URI at the robot's"
        )
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_DFL)
    rospy.init_node(name, argv=[name, *args])
