"""ROS 2 shells around the core: message conversions and nodes (needs the ``ros`` extra).

Importing this package does not import rclpy; each module that needs it goes through
``markerservo.ros._rclpy`` so that a missing ROS install is one clear MarkerServoError.
Layout (so that the servo and sim nodes slot in beside the detector):

- ``convert``      pure message <-> NumPy / CameraModel / Command conversions
- ``fields``       the Pose / Twist / Odometry fields ROS 1 and ROS 2 share (no imports)
- ``params``       node parameters as dataclasses: declare, read, load from a params YAML
- ``qos``          the QoS profiles every node uses
- ``diagnostics``  rate / latency statistics and their message form
- ``throttle``     "log once, then at most every N s" for per-frame errors
- ``detector_core`` the detector's logic on NumPy images (no ROS imports)
- ``sim_core``     the sim node's stamps and ground truth (no ROS imports)
- ``detector_node`` the rclpy Node shell (``python -m markerservo.ros.detector_node``)
"""
