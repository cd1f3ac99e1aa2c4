"""The renderer's fast paths draw what the plain one does (issue 16): gray frames are the
gray of the colour ones, culling drops nothing visible, a fixed camera's kept background
is the one it would draw, and every camera of a crowded world draws only what it sees."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from markerservo.errors import MarkerServoError
from markerservo.markers import Detector
from markerservo.messages import Command
from markerservo.pose import forward_camera
from markerservo.sim import (
    CameraSpec,
    MarkerSpec,
    RobotSpec,
    SceneGeometry,
    World,
    load_scene,
    upright_pose,
)
from markerservo.sim.render import (
    Effects,
    apply_effects,
    item_name,
    render_clean,
    render_counted,
)

SCENES = ["chase", "chase_moving", "search", "robomaster_pick", "overhead_arena"]


def ring_world(n: int, color: bool = True) -> World:
    """``n`` TurtleBot3s driving a 1.2 m circle, each with a camera and a marker on its back."""
    scene = load_scene("chase")
    cam = scene.cameras[0]
    circle = [(1.2 * math.cos(a), 1.2 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 25)]
    scene.robots, scene.cameras = [], []
    scene.markers = [MarkerSpec(0, 0.1, upright_pose(0.0, 0.0, 0.1, 0.0))]
    for k in range(n):
        a = 2 * math.pi * k / n
        path = np.array(circle[k * 24 // n :] + circle[1 : k * 24 // n + 1])
        scene.robots.append(RobotSpec(f"r{k}", "turtlebot3_burger", 1.2 * math.cos(a),
                                      1.2 * math.sin(a), a + math.pi / 2, path=path))  # fmt: skip
        scene.cameras.append(CameraSpec(f"cam{k}", cam.model, forward_camera(0.04, 0.0, 0.1),
                                        f"r{k}", 30.0))  # fmt: skip
        scene.markers.append(MarkerSpec(k + 1, 0.08, upright_pose(-0.1, 0.0, 0.1, math.pi),
                                        mount=f"r{k}"))  # fmt: skip
    scene.controlled, scene.primary_camera = "r0", "cam0"
    return World(scene, seed=0, color=color)


def views(world: World, steps: int = 3) -> list[tuple[str, float]]:
    """(camera, time) of a few frames while the robot turns on the spot."""
    out = []
    for _ in range(steps):
        world.step(Command(0.05, 0.0, 0.8))
        out += [(name, world.time) for name in world.cameras]
    return out


@pytest.mark.parametrize("scene", SCENES)
def test_gray_is_the_gray_of_colour(scene: str) -> None:
    world = World.from_scene(scene, seed=0)
    det = Detector(sorted({m.dictionary for m in world.scene.markers}))
    found = 0
    for name, t in views(world):
        cam = world.cameras[name]
        geo = world.geometry(t, cam.robot)
        T = world.camera_pose(name, t)
        colour = render_clean(cam.model, T, geo)
        gray = render_clean(cam.model, T, geo, gray=True)
        assert gray.shape == colour.shape[:2] and gray.dtype == np.uint8
        ref = cv2.cvtColor(colour, cv2.COLOR_BGR2GRAY)
        diff = np.abs(gray.astype(int) - ref)
        assert diff.mean() <= 0.5 and np.percentile(diff, 99.9) <= 2
        a = {d.id: d.corners for d in det.detect(colour)}
        b = {d.id: d.corners for d in det.detect(gray)}
        assert a.keys() == b.keys()
        for i in a:
            assert np.abs(a[i] - b[i]).max() <= 0.05
        found += len(a)
    if scene != "search":  # its marker is behind the robot at the start
        assert found > 0


def test_gray_effects_are_the_gray_of_colour_effects() -> None:
    world = World.from_scene("chase", seed=0)
    cam = world.cameras["front"]
    geo, T = world.geometry(0.0, cam.robot), world.camera_pose("front", 0.0)
    colour = render_clean(cam.model, T, geo)
    gray = render_clean(cam.model, T, geo, gray=True)
    for fx in (Effects(noise_sigma=3.0), Effects(noise_sigma=2.0, contrast=0.9, gamma=1.1,
                                                  brightness=5, jpeg_quality=85)):  # fmt: skip
        a = apply_effects(colour.copy(), fx, np.random.default_rng(3))
        b = apply_effects(gray.copy(), fx, np.random.default_rng(3))
        diff = np.abs(b.astype(int) - cv2.cvtColor(a, cv2.COLOR_BGR2GRAY))
        assert b.ndim == 2 and diff.mean() <= 1.0
        noise = b.astype(int) - gray
        assert 1.0 < noise[(gray > 20) & (gray < 235)].std() < 4.0  # noise is there


def test_gray_world_frames_seeded_and_detected() -> None:
    a = World.from_scene("chase_moving", seed=4, color=False)
    b = World.from_scene("chase_moving", seed=4)
    b.set_color("front", False)
    for _ in range(5):
        fa, fb = a.step(Command(0.05, 0.0, 0.1)), b.step(Command(0.05, 0.0, 0.1))
    assert fa.images["front"].ndim == 2
    assert np.array_equal(fa.images["front"], fb.images["front"])
    assert [d.id for d in Detector().detect(fa.images["front"])] == [0]


@pytest.mark.parametrize("n", [4, 8])
def test_culling_changes_no_pixel_and_drops_robots_out_of_view(n: int) -> None:
    world = ring_world(n)
    dropped = 0
    for name, t in views(world, 4):
        cam = world.cameras[name]
        geo, T = world.geometry(t, cam.robot), world.camera_pose(name, t)
        culled, drawn = render_counted(cam.model, T, geo)
        full, drawn_all = render_counted(cam.model, T, geo, cull=False)
        assert np.array_equal(culled, full)
        # every robot that changes a pixel on its own is drawn
        bare = SceneGeometry(geo.background_color, geo.background, ())
        empty = render_clean(cam.model, T, bare)
        for it in geo.items:
            alone = render_clean(cam.model, T, SceneGeometry(geo.background_color,
                                                             geo.background, (it,)))  # fmt: skip
            if not np.array_equal(alone, empty):
                assert item_name(it) in drawn.names
        assert drawn.names <= drawn_all.names
        dropped += len(drawn_all.names) - len(drawn.names)
    assert dropped > 0


def test_culling_keeps_robots_partly_in_view_at_the_border() -> None:
    world = ring_world(2)
    cam = world.cameras["cam0"]
    hfov = 2 * math.atan(cam.model.size[0] / 2 / cam.model.fx)
    world.set_robot_pose("r1", 1.0, 0.0, 0.0)
    seen_partly = 0
    # turn r0 so that r1 sweeps across the left and right image borders
    for yaw_off in np.linspace(hfov / 2 - 0.3, hfov / 2 + 0.3, 13):
        for side in (-1, 1):
            world.set_robot_pose("r0", 0.0, 0.0, side * yaw_off)
            geo, T = world.geometry(None, "r0"), world.camera_pose("cam0")
            culled, drawn = render_counted(cam.model, T, geo)
            full, _ = render_counted(cam.model, T, geo, cull=False)
            assert np.array_equal(culled, full)
            bare = render_clean(cam.model, T, SceneGeometry(geo.background_color, geo.background))
            robot = np.any(full != bare, axis=2)
            if robot.any() and not robot[:, 1:-1].all():
                seen_partly += int(robot[:, 0].any() or robot[:, -1].any())
                assert "r1" in drawn.names
    assert seen_partly >= 2


def test_eight_robots_each_camera_draws_only_what_it_sees() -> None:
    world = ring_world(8, color=False)
    world.step()
    for name, cam in world.cameras.items():
        geo, T = world.geometry(world.time, cam.robot), world.camera_pose(name)
        _, drawn = render_counted(cam.model, T, geo, gray=True)
        robots = {n for n in drawn.names if n.startswith("r")}
        assert cam.robot not in robots
        assert len(robots) <= 4  # a 62 degree view of a ring of 8 sees a few of the others


@pytest.mark.parametrize("scene", ["overhead_arena", "robomaster_pick"])
def test_kept_static_background_is_the_one_drawn(scene: str) -> None:
    world = World.from_scene(scene, seed=0)
    for _ in range(4):
        world.step(Command(0.1, 0.0, 0.5))
        for name, cam in world.cameras.items():
            geo, T = world.geometry(world.time, cam.robot), world.camera_pose(name)
            plain = SceneGeometry(geo.background_color, geo.background, geo.items, geo.bounds)
            for gray in (False, True):
                kept = world.render_camera(name, effects=False) if not gray else \
                    render_clean(cam.model, T, geo, gray=True)  # fmt: skip
                assert np.array_equal(kept, render_clean(cam.model, T, plain, gray=gray))


def test_gray_world_with_every_effect_is_the_gray_of_colour() -> None:
    fx = {"noise_sigma": 2.5, "exposure": 0.02, "blur_samples": 4, "jpeg_quality": 85,
          "lighting_swing": 10, "contrast": 0.9, "gamma": 1.1}  # fmt: skip
    ov = {"cameras": {"front": {"effects": fx}}}
    a = World.from_scene("chase_moving", seed=1, overrides=ov)
    b = World.from_scene("chase_moving", seed=1, overrides=ov, color=False)
    for _ in range(4):
        fa, fb = a.step(Command(0.1, 0.0, 0.5)), b.step(Command(0.1, 0.0, 0.5))
        ga, gb = fa.images["front"], fb.images["front"]
        assert gb.shape == ga.shape[:2]
        assert np.abs(gb.astype(int) - cv2.cvtColor(ga, cv2.COLOR_BGR2GRAY)).mean() <= 1.0


def test_runner_renders_gray_unless_colour_is_shown(tmp_path: Path) -> None:
    from markerservo.runner import RunConfig, run

    for video, out, gray in ((False, None, True), (True, tmp_path / "run", False)):
        world = World.from_scene("chase", seed=0)
        cfg = RunConfig("chase", "chase", duration=0.5, out_dir=out, video=video, profile="ideal")
        run(cfg, world=world)
        assert world.cameras["front"].color is not gray
        assert world.render_camera("front").ndim == (2 if gray else 3)


def test_a_camera_can_render_only_every_nth_capture_in_colour() -> None:
    world = World.from_scene("chase", seed=0)
    world.set_color("front", True, every=3)
    dims = [world.step(Command(0.0, 0.0, 0.3)).images["front"].ndim for _ in range(7)]
    assert dims == [3, 2, 2, 3, 2, 2, 3]
    with pytest.raises(MarkerServoError, match="every must be an integer >= 1"):
        world.set_color("front", True, every=0)


def test_a_run_video_renders_colour_only_for_the_frames_it_keeps(tmp_path: Path) -> None:
    from markerservo import runner
    from markerservo.report.video import read_video

    world = World.from_scene("chase", seed=0)
    r = runner.run(runner.RunConfig("chase", "chase", duration=1.0, out_dir=tmp_path,
                                    settle_s=None, profile="ideal"), world=world)  # fmt: skip
    assert world.cameras["front"].color_every == runner.VIDEO_EVERY
    _, frames = read_video(tmp_path / "video.mp4")
    kept = -(-r.metrics["camera_frames"] // runner.VIDEO_EVERY)
    assert len(frames) == r.metrics["video_frames"] == kept > 0
    # colour frames (the scene's floor and walls are not gray), not gray ones made BGR
    assert all(np.abs(f[..., 0].astype(int) - f[..., 2]).mean() > 2.0 for f in frames)


def test_the_world_never_reuses_a_delivered_frame() -> None:
    """The run video draws a frame after later steps (on its thread), without a copy."""
    fx = {"noise_sigma": 2.0, "exposure": 0.02, "blur_samples": 3, "jpeg_quality": 85}
    for overrides in (None, {"cameras": {"front": {"effects": fx}}}):
        world = World.from_scene("chase", seed=0, overrides=overrides)
        first = world.step(Command(0.1, 0.0, 0.3)).images["front"]
        kept = first.copy()
        later = [world.step(Command(0.1, 0.0, 0.3)).images["front"] for _ in range(5)]
        assert np.array_equal(first, kept)
        assert not any(np.shares_memory(first, f) for f in later)
