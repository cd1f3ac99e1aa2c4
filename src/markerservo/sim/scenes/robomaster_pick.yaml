# Seed 001: a RoboMaster EP picks a marked box (ids 55, 56, 57, on cuboids of different
# heights) and then follows a Thymio II carrying marker 74 on an upright tile.
name: robomaster_pick
description: RoboMaster EP, three marked boxes at different heights, a Thymio with marker 74 driving a path once and stopping
physics_hz: 100
floor: {color: [175, 175, 170]}
room: {size: [4, 3.2], center: [0.3, 0], wall_height: 0.5, wall_color: [210, 210, 215]}
robots:
  robomaster:
    type: robomaster_ep
    # 0.72 m from the box faces: at 640x360 all three 5 cm markers are detected in every
    # frame from here (and from 0.15 m further back); from x = -0.7 only box 55 is.
    pose: [-0.4, 0.0, 0]
    controlled: true
  # Seed 001: the Thymio "goes in specific path where at the end it instructs the
  # Robomaster to stop and put the object down": it drives away from the boxes, north then
  # west in gentle turns (so its tile stays in the follower's view), and stops for good at
  # the path's end (~32 s), where the RoboMaster closes up behind it and releases the box.
  thymio:
    type: thymio
    pose: [-0.2, 0.75, 90]
    path: [[-0.2, 0.75], [-0.25, 1.0], [-0.45, 1.22], [-0.8, 1.32], [-1.15, 1.32]]
    path_speed: 0.04
    path_mode: once
cameras:
  arm:
    robot: robomaster
    # On the arm above the gripper, kept level by the gimbal (seed 001, section 2.4): no
    # mount, the RoboMaster EP's camera mount (markerservo.robots: x 0.12, z 0.22, level).
    # Optimal camera matrix from the spec sheet (seed 001, section 2.3.2): 120 deg FOV.
    # 640x360: the EP streams 360p/540p/720p, and seed 001 section 4.1.3 works with a "low
    # camera resolution" (also 3x faster to render and detect than 1280x720).
    intrinsics: {width: 640, height: 360, hfov_deg: 120}
    fps: 30
    effects: {noise_sigma: 1.5}
obstacles:           # the cuboids the boxes stand on
  stand_56: {center: [0.35, 0.0], size: [0.08, 0.08, 0.06], color: [120, 120, 125]}
  stand_57: {center: [0.35, -0.40], size: [0.08, 0.08, 0.12], color: [120, 120, 125]}
# Graspable 6 cm boxes (half of it is the behaviour's grasp_depth), each with a 5 cm marker
# (half a cell of quiet zone, so that it fits the face) on the face towards the robot.
objects:
  box_55:
    center: [0.35, 0.40]
    size: [0.06, 0.06, 0.06]
    color: wood
    markers: [{id: 55, size: 0.05, quiet_cells: 0.5, face: "-x"}]
  box_56:
    center: [0.35, 0.0]
    z: 0.06
    size: [0.06, 0.06, 0.06]
    color: wood
    markers: [{id: 56, size: 0.05, quiet_cells: 0.5, face: "-x"}]
  box_57:
    center: [0.35, -0.40]
    z: 0.12
    size: [0.06, 0.06, 0.06]
    color: wood
    markers: [{id: 57, size: 0.05, quiet_cells: 0.5, face: "-x"}]
markers:
  - id: 74
    size: 0.08
    # An upright tile at the back of the Thymio, facing the follower (seed 001, 4.1.3), on a
    # mast: centred 0.2 m up, so that a box carried 0.12 m up does not hide its lower edge
    # (the Thymio's marker mount in markerservo.robots: x -0.045, z 0.2, facing back).
    mount: {robot: thymio}
