"""World: a TurtleBot3 and a marker in a room, stepped with commands; truth vs pixels;
the same scene and seed give byte-identical frames and trajectories (issue 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from markerservo.camera import CameraModel
from markerservo.markers import Detector
from markerservo.messages import Command
from markerservo.pose import forward_camera
from markerservo.sim import (
    BoxSpec,
    CameraSpec,
    MarkerSpec,
    RobotSpec,
    Scene,
    World,
    upright_pose,
)


def tb3_scene(marker_xy: tuple[float, float] = (1.2, 0.1), noise: float = 0.0) -> Scene:
    from markerservo.sim.render import Effects

    cam = CameraModel.from_fov(640, 480, 62.2, name="front")
    return Scene(
        name="test",
        robots=[RobotSpec("tb3", "turtlebot3_burger", 0.0, 0.0, 0.0)],
        cameras=[
            CameraSpec(
                "front",
                cam,
                forward_camera(0.04, 0.0, 0.1),
                "tb3",
                30.0,
                0.0,
                Effects(noise_sigma=noise),
            )
        ],
        markers=[MarkerSpec(0, 0.1, upright_pose(*marker_xy, 0.1, math.pi))],
        controlled="tb3",
    )


def test_static_marker_rendered_and_found_at_true_corners() -> None:
    world = World(tb3_scene())
    assert world.dt == pytest.approx(1 / 30)
    obs = world.step(Command.stop())
    img = obs.images["front"]
    assert img.shape == (480, 640, 3) and img.dtype == np.uint8
    assert obs.stamps["front"] == pytest.approx(obs.time)
    found = Detector("DICT_5X5_250").detect(img)
    truth = world.truth()
    vis = truth.visible["front"]
    assert [d.id for d in found] == [v.id for v in vis] == [0]
    err = np.sqrt(np.mean(np.sum((found[0].corners - vis[0].corners) ** 2, axis=1)))
    assert err < 0.5
    # True pose: 1.2 m ahead of a camera 4 cm in front of base_link.
    assert vis[0].T_cam_marker[2, 3] == pytest.approx(1.16, abs=1e-9)


def test_commands_saturated_and_integrated() -> None:
    world = World(tb3_scene())
    for _ in range(90):  # 3 s
        obs = world.step(Command(5.0, 1.0, 0.0))
    st = world.truth().robots["tb3"]
    assert st.v == pytest.approx(0.22)
    assert st.vy == 0.0  # differential drive ignores vy
    # Accelerates at 1 m/s^2 to 0.22 m/s: 0.22 * 3 - 0.22^2 / 2 travelled.
    assert st.x == pytest.approx(0.22 * 3 - 0.22**2 / 2, abs=0.005)
    assert obs.odometry.x == pytest.approx(st.x, abs=1e-9)  # no noise: odometry exact
    for _ in range(60):
        world.step(Command(0.0, 0.0, -10.0))
    assert world.truth().robots["tb3"].w == pytest.approx(-2.84)


def test_same_seed_same_frames_and_trajectory() -> None:
    def run(seed: int) -> tuple[list[bytes], tuple[float, float, float]]:
        sc = tb3_scene(noise=3.0)
        sc.robots[0].slip_noise = 0.05
        sc.robots[0].odom_noise = 0.02
        w = World(sc, seed=seed)
        frames = []
        for k in range(20):
            obs = w.step(Command(0.1, 0, 0.3 * math.sin(k / 5)))
            frames.append(obs.images["front"].tobytes())
        st = w.truth().robots["tb3"]
        return frames, (st.x, st.y, st.theta)

    a, b, c = run(4), run(4), run(5)
    assert a == b
    assert a[0] != c[0] and a[1] != c[1]


def test_moving_marker_follows_its_path() -> None:
    world = World.from_scene("chase_moving", overrides={"cameras": {"front": {"effects": {}}}})
    y0 = world.truth().marker_poses[0][1, 3]
    for _ in range(30):
        world.step()
    y1 = world.truth().marker_poses[0][1, 3]
    assert y1 - y0 == pytest.approx(0.1, abs=1e-6)  # 0.1 m/s for 1 s
    for _ in range(30 * 12):
        world.step()
    y = world.truth().marker_poses[0][1, 3]
    assert -0.3 - 1e-9 <= y <= 0.7 + 1e-9  # ping-pong stays on the path


def test_take_marker_away_and_back_and_move_it() -> None:
    world = World(tb3_scene())
    det = Detector()
    assert [d.id for d in det.detect(world.step().images["front"])] == [0]
    world.set_marker_visible(0, False)
    obs = world.step()
    assert det.detect(obs.images["front"]) == []
    assert world.truth().visible["front"] == []
    world.set_marker_visible(0, True)
    world.set_marker_pose(0, upright_pose(0.8, 0.5, 0.1, -math.pi / 2))  # now beside, edge-on
    assert det.detect(world.step().images["front"]) == []
    world.set_robot_pose("tb3", 0.8, 0.0, math.pi / 2)  # face it
    obs = world.step()
    assert [d.id for d in det.detect(obs.images["front"])] == [0]
    assert world.truth().visible["front"][0].T_cam_marker[2, 3] == pytest.approx(0.46, abs=1e-9)


def test_collision_stops_robot_and_is_reported() -> None:
    sc = tb3_scene()
    sc.obstacles.append(BoxSpec("red_block", (0.6, 0.0), (0.2, 0.2, 0.2)))
    world = World(sc)
    hits = []
    for _ in range(150):
        obs = world.step(Command(0.2, 0.0, 0.0))
        hits += obs.collisions
    st = world.truth().robots["tb3"]
    assert hits and set(hits) == {"red_block"}
    assert st.x == pytest.approx(0.5 - 0.105, abs=0.005)  # footprint touches the face
    assert st.v == 0.0
    assert world.truth().collisions["tb3"] >= 1
    assert world.truth().footprint_overlap("tb3", margin=0.01) == ["red_block"]
    for _ in range(30):  # it can back away
        world.step(Command(-0.1, 0.0, 0.0))
    assert world.truth().robots["tb3"].x < 0.35


def test_gripper_holds_object_between_jaws_and_carries_it() -> None:
    world = World.from_scene("robomaster_pick", overrides={"cameras": {"arm": {"effects": {}}}})
    # Place the robot so box_56 (centre x 0.35) is between the open jaws.
    world.set_robot_pose("robomaster", 0.35 - 0.22, 0.0, 0.0)
    obs = world.step(Command.stop("close"))
    for _ in range(20):
        obs = world.step(Command.stop())
    assert obs.gripper_holding == "box_56"
    assert world.truth().held["robomaster"] == "box_56"
    for _ in range(30):
        obs = world.step(Command(0.0, 0.2, 0.0))  # strafe left 0.2 m (accel-limited)
    T = world.truth().object_poses["box_56"]
    rob = world.truth().robots["robomaster"]
    assert T[1, 3] == pytest.approx(rob.y, abs=1e-9)
    assert T[1, 3] > 0.15
    assert 56 in world.truth().marker_poses
    world.step(Command.stop("open"))
    assert world.truth().held["robomaster"] is None
    for _ in range(10):
        world.step(Command(-0.2, 0.0, 0.0))  # back away: the box stays where it was put
    T2 = world.truth().object_poses["box_56"]
    assert T2[:2, 3] == pytest.approx(T[:2, 3], abs=0.02)
    assert T2[2, 3] == 0.0  # put down off its stand: it rests on the floor


def test_gripper_closes_on_nothing_when_object_outside_jaws() -> None:
    world = World.from_scene("robomaster_pick", overrides={"cameras": {"arm": {"effects": {}}}})
    world.set_robot_pose("robomaster", -0.2, 0.0, 0.0)
    for _ in range(20):
        obs = world.step(Command.stop("close"))
    assert obs.gripper_holding is None


def test_thymio_follows_its_scripted_path() -> None:
    loop = {"pose": [0.9, -0.9, 90], "path": [[0.9, -0.9], [0.9, 0.9], [1.6, 0.9], [1.6, -0.9]],
            "path_speed": 0.08, "path_mode": "loop"}  # fmt: skip
    world = World.from_scene(
        "robomaster_pick",
        overrides={"cameras": {"arm": {"fps": 10}}, "robots": {"thymio": loop}},
    )
    start = world.truth().robots["thymio"]
    for _ in range(100):  # 10 s at 0.08 m/s along x = 0.9 towards y = 0.9
        world.step()
    st = world.truth().robots["thymio"]
    assert st.x == pytest.approx(0.9, abs=0.02)
    assert st.y - start.y == pytest.approx(0.8, abs=0.08)
    T74 = world.truth().marker_poses[74]
    assert T74[1, 3] < st.y  # the tile is at its back


def test_camera_rates_and_latency() -> None:
    sc = tb3_scene()
    from dataclasses import replace

    slow = replace(sc.cameras[0], name="slow", fps=10.0, latency=0.05)
    sc.cameras.append(slow)
    world = World(sc)
    got = []
    for _ in range(9):
        obs = world.step()
        assert "front" in obs.images
        if "slow" in obs.images:
            got.append((round(obs.time, 4), round(obs.stamps["slow"], 4)))
    # Captured at 0.1 s, 0.2 s; delivered 50 ms later, at the next control period.
    assert got == [(0.1667, 0.1), (0.2667, 0.2)]


def test_motion_blur_smears_a_moving_view() -> None:
    sc = tb3_scene()
    from dataclasses import replace

    from markerservo.sim.render import Effects

    sc.cameras[0] = replace(sc.cameras[0], effects=Effects(exposure=0.03, blur_samples=6))
    world = World(sc)
    still = world.step().images["front"]
    for _ in range(30):
        obs = world.step(Command(0.0, 0.0, 2.84))
    moving = obs.images["front"]
    sharp = world.render_camera("front", effects=False)

    def edges(img: np.ndarray) -> float:
        g = img.mean(axis=2)
        return float(np.abs(np.diff(g, axis=1)).max())

    assert edges(moving) < 0.8 * edges(sharp)
    assert edges(still) > 200  # standing still: sharp black/white edges


def test_wall_collision_and_odometry_drift() -> None:
    from markerservo.sim import WallSpec

    sc = tb3_scene()
    sc.walls.append(WallSpec("wall_east", (1.0, -1.0), (1.0, 1.0)))
    sc.robots[0].slip_noise = 0.05
    sc.robots[0].odom_noise = 0.05
    world = World(sc, seed=2)
    hits = []
    for k in range(240):
        obs = world.step(Command(0.22, 0.0, 0.2 * math.sin(k / 10)))
        hits += obs.collisions
    st = world.truth().robots["tb3"]
    assert "wall_east" in hits
    assert st.x < 1.0 - 0.025 - 0.1  # stopped at the wall's face, not through it
    odo = obs.odometry
    assert math.hypot(odo.x - st.x, odo.y - st.y) > 1e-3  # slip and drift: they differ


def test_marker_mounted_on_robot_moves_with_it() -> None:
    from markerservo.pose import yaw_of

    world = World.from_scene("overhead_arena", overrides={"cameras": {"overhead": {"effects": {}}}})
    assert world.controlled == "tb3" and world.primary_camera == "overhead"
    for _ in range(45):
        obs = world.step(Command(0.15, 0.0, 0.4))
    st = world.truth().robots["tb3"]
    T0 = world.truth().marker_poses[0]
    # Flat on top, 3.2 cm behind base_link, x axis along the robot's heading.
    assert T0[0, 3] == pytest.approx(st.x - 0.032 * math.cos(st.theta), abs=1e-9)
    assert T0[2, 3] == pytest.approx(0.193)
    assert yaw_of(T0) == pytest.approx(st.theta, abs=1e-9)
    found = {d.id: d for d in Detector().detect(obs.images["overhead"])}
    vis = {v.id: v for v in world.truth().visible["overhead"]}
    assert set(found) == set(vis) == {0, 1}
    err = np.sqrt(np.mean(np.sum((found[0].corners - vis[0].corners) ** 2, axis=1)))
    assert err < 1.0  # a 17 px marker through the fisheye


def test_carried_marker_keeps_facing_the_robot() -> None:
    world = World.from_scene("chase_moving", overrides={"cameras": {"front": {"effects": {}}}})
    for _ in range(40):
        world.step(Command(0.0, 0.0, 0.3))
        tr = world.truth()
        T, r = tr.marker_poses[0], tr.robots["tb3"]
        to_robot = np.array([r.x - T[0, 3], r.y - T[1, 3]])
        normal = T[:2, 2]
        cosang = float(to_robot @ normal / np.linalg.norm(to_robot) / np.linalg.norm(normal))
        assert cosang == pytest.approx(1.0, abs=1e-9)
        assert T[:3, 1] == pytest.approx([0.0, 0.0, 1.0])  # still upright


# --- determinism (issue 3) -------------------------------------------------------------

NOISY = {
    "robots": {"tb3": {"noise": {"slip": 0.05, "odom_drift": 0.02}}},
    "cameras": {"front": {"effects": {"noise_sigma": 3.0, "exposure": 0.01, "jpeg_quality": 85}}},
}


def trace(seed: int) -> tuple[list[bytes], list[tuple[float, ...]]]:
    world = World.from_scene("chase_moving", seed=seed, overrides=NOISY)
    frames, poses = [], []
    for k in range(45):
        obs = world.step(Command(0.15, 0.0, 0.8 * np.sin(k / 7.0)))
        frames.extend(img.tobytes() for img in obs.images.values())
        r = world.truth().robots["tb3"]
        o = obs.odometry
        poses.append((r.x, r.y, r.theta, o.x, o.y, o.theta))
    return frames, poses


def test_same_seed_same_bytes_and_path_other_seed_differs() -> None:
    frames_a, poses_a = trace(11)
    frames_b, poses_b = trace(11)
    assert len(frames_a) == 45
    assert frames_a == frames_b
    assert poses_a == poses_b
    frames_c, poses_c = trace(12)
    assert frames_a != frames_c  # noise and slip come from the seed
    assert poses_a != poses_c
