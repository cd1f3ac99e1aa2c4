# Seed 000, task 2 (search and stop): the marker is behind the robot, off to its left,
# so it must rotate in place to find it.
name: search
description: TurtleBot3 Burger must rotate to find a marker standing behind it
physics_hz: 100
floor: {color: [165, 160, 150]}
room: {size: [4, 4], center: [0, 0], wall_height: 0.5, wall_color: [215, 210, 200]}
robots:
  tb3:
    type: turtlebot3_burger
    pose: [0.2, -0.2, 0]
    controlled: true
cameras:
  front:
    robot: tb3
    # no mount: the Burger's camera mount (markerservo.robots: x 0.04, z 0.10, level)
    intrinsics: {width: 640, height: 480, hfov_deg: 62.2}
    fps: 30
    effects: {noise_sigma: 2.0}
markers:
  - id: 0
    size: 0.10
    upright: {x: -0.9, y: 0.6, z: 0.10, facing_deg: -30}
