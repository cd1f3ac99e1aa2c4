"""ROS 1 (Noetic) shells around the same cores as ``markerservo.ros`` (the ROS 2 nodes).

Importing this package imports nothing of ROS; each node module activates rospy through
``markerservo.ros1._rospy`` (Debian's ROS 1 packages, seen narrowly from the venv), so a
missing install is one MarkerServoError naming the apt command. Layout:

- ``_rospy``        find rospy and ROS 1's messages without the rest of dist-packages
- ``convert``       ROS 1 messages <-> NumPy / CameraModel / Command (no cv_bridge)
- ``params``        private ``~name`` parameters into the ROS 2 shell's config dataclasses
- ``node``          start-up shared by the nodes (master check, signals)
- ``servo_node``    ``ServoCore`` over rospy: cmd_vel, servo/state, seed 002's estimated_pose
- ``sim_bridge``    the simulator over rospy (camera, odom, truth out; cmd_vel in)
- ``detector_node`` ``DetectorCore`` over rospy: marker poses out
"""
