# Seed 002: a fixed fish-eye camera looks down on a 2 x 1.5 m arena with red boxes; the
# TurtleBot3 carries marker 0 flat on its top (x axis = robot forward), the target is
# marker 1 flat on the floor, its x axis the parking heading. Markers are 15 x 15 cm.
name: overhead_arena
description: Overhead fish-eye camera over an arena with red obstacles; TurtleBot3 with marker 0 on top, target marker 1
physics_hz: 100
floor: {color: [200, 200, 195]}
room: {size: [2.0, 1.5], center: [0, 0], wall_height: 0.12, wall_color: [90, 90, 90]}
robots:
  tb3:
    type: turtlebot3_burger
    pose: [-0.7, -0.45, 0]
    controlled: true
cameras:
  overhead:
    position: [0.0, 0.0, 2.0]
    look_at: [0.0, 0.0, 0.0]
    # Intrinsics of seed 002's calibration (ost_real.yaml), as an equidistant fisheye.
    intrinsics:
      width: 640
      height: 480
      model: fisheye
      K: [244.09275, 243.87081, 287.49266, 212.51607]
      dist: [0.010984, -0.005869, 0.0, 0.0]
    fps: 30
    effects: {noise_sigma: 2.0}
  front:
    robot: tb3
    # no mount: the Burger's camera mount (markerservo.robots)
    intrinsics: {width: 640, height: 480, hfov_deg: 62.2}
    fps: 15
primary_camera: overhead
obstacles:
  red_1: {center: [-0.2, -0.35], size: [0.2, 0.2, 0.2], color: red}
  red_2: {center: [0.15, 0.30], size: [0.2, 0.2, 0.2], color: red}
  red_3: {center: [0.45, -0.30], size: [0.2, 0.2, 0.2], color: red}
markers:
  - id: 0
    size: 0.15
    # The Burger's marker mount (markerservo.robots): flat on the top plate, centred over
    # the body (x -0.032 m in base_link), 0.193 m up, x axis forward.
    mount: {robot: tb3}
  - id: 1
    size: 0.15
    flat: {x: 0.7, y: 0.45, z: 0.0005, heading_deg: 90}
