"""World: a TurtleBot3 and a marker in a room, stepped with commands; truth vs pixels."""

from __future__ import annotations

import math

import numpy as np
import pytest

from markerservo.camera import CameraModel
from markerservo.markers import Detector
from markerservo.messages import Command
from markerservo.pose import forward_camera
from markerservo.sim import (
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
