# Seed 000, task 3 with a moving target: the marker slides sideways at 0.1 m/s, back and
# forth over 1 m, held by a person who keeps it turned towards the robot, so the chase
# controller must track it (lab question 3).
name: chase_moving
description: TurtleBot3 Burger chasing a marker that moves laterally at 0.1 m/s (back and forth)
physics_hz: 100
floor: {color: [165, 160, 150]}
room: {size: [4, 4], center: [0, 0], wall_height: 0.5, wall_color: [215, 210, 200]}
robots:
  tb3:
    type: turtlebot3_burger
    pose: [-0.8, -0.3, 0]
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
    upright: {x: 0.61, y: 0.21, z: 0.10, facing_deg: 195}
    motion:
      path: [[0.61, -0.30], [0.61, 0.70]]   # world x, y (m); height kept
      speed: 0.10
      mode: pingpong
      face: tb3          # carried by a person who keeps it turned towards the robot
