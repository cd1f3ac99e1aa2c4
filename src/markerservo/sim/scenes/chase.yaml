# Seed 000 (lab 5): a TurtleBot3 Burger with its Raspberry Pi camera chases an ArUco
# marker (DICT_5X5_250) standing on the floor 1.5 m ahead, off to the left.
name: chase
description: TurtleBot3 Burger, forward camera, one upright 5X5_250 marker 1.5 m ahead at an angle
physics_hz: 100
floor: {color: [165, 160, 150]}
room: {size: [4, 4], center: [0, 0], wall_height: 0.5, wall_color: [215, 210, 200]}
robots:
  tb3:
    type: turtlebot3_burger
    pose: [-0.8, -0.3, 0]          # x, y (m), heading (deg)
    controlled: true
cameras:
  front:
    robot: tb3
    # no mount: the Burger's camera mount (markerservo.robots: x 0.04, z 0.10, level)
    intrinsics: {width: 640, height: 480, hfov_deg: 62.2}   # Raspberry Pi camera v2
    fps: 30
    latency: 0.0
    effects: {noise_sigma: 2.0}
markers:
  - id: 0
    size: 0.10
    upright: {x: 0.61, y: 0.21, z: 0.10, facing_deg: 195}
