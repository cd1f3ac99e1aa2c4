# Seed 001: a RoboMaster EP picks a marked box (ids 55, 56, 57, on cuboids of different
# heights) and then follows a Thymio II carrying marker 74 on an upright tile.
name: robomaster_pick
description: RoboMaster EP, three marked boxes at different heights, a Thymio with marker 74 on a scripted loop
physics_hz: 100
floor: {color: [175, 175, 170]}
room: {size: [4, 3.2], center: [0.3, 0], wall_height: 0.5, wall_color: [210, 210, 215]}
robots:
  robomaster:
    type: robomaster_ep
    pose: [-0.7, 0.0, 0]
    controlled: true
  thymio:
    type: thymio
    pose: [0.9, -0.9, 90]
    path: [[0.9, -0.9], [0.9, 0.9], [1.6, 0.9], [1.6, -0.9]]
    path_speed: 0.08
    path_mode: loop
cameras:
  arm:
    robot: robomaster
    # On the arm above the gripper, kept level by the gimbal (seed 001, section 2.4).
    mount: {x: 0.12, y: 0.0, z: 0.22, pitch_deg: 0}
    # Optimal camera matrix from the spec sheet (seed 001, section 2.3.2): 120 deg FOV.
    intrinsics: {width: 1280, height: 720, hfov_deg: 120}
    fps: 30
    effects: {noise_sigma: 1.5}
obstacles:           # the cuboids the boxes stand on
  stand_56: {center: [0.35, 0.0], size: [0.08, 0.08, 0.06], color: [120, 120, 125]}
  stand_57: {center: [0.35, -0.40], size: [0.08, 0.08, 0.12], color: [120, 120, 125]}
objects:             # graspable boxes, each with its marker on the face towards the robot
  box_55:
    center: [0.35, 0.40]
    size: [0.05, 0.05, 0.05]
    color: wood
    markers: [{id: 55, size: 0.04, face: "-x"}]
  box_56:
    center: [0.35, 0.0]
    z: 0.06
    size: [0.05, 0.05, 0.05]
    color: wood
    markers: [{id: 56, size: 0.04, face: "-x"}]
  box_57:
    center: [0.35, -0.40]
    z: 0.12
    size: [0.05, 0.05, 0.05]
    color: wood
    markers: [{id: 57, size: 0.04, face: "-x"}]
markers:
  - id: 74
    size: 0.08
    # An upright tile at the back of the Thymio, facing the follower (seed 001, 4.1.3).
    mount: {robot: thymio, upright: {x: -0.045, y: 0.0, z: 0.11, facing_deg: 180}}
