"""overhead-nav (seed 002) step by step on frames rendered by the simulator's overhead
fish-eye: planning, waiting and failing, re-planning on a corridor exit or a moved box."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from markerservo.behaviors import OverheadNav, make_behavior
from markerservo.behaviors.overhead_nav import distance_to_segment, zoom_to_grid
from markerservo.errors import MarkerServoError
from markerservo.messages import Command, Observation
from markerservo.sim.arenas import ArenaLayout, Box, wall_layout
from markerservo.sim.scene import load_scene
from markerservo.sim.world import SimObservation, World

FPS = 10.0


def default_world() -> World:
    scene = load_scene("overhead_arena", {"cameras": {"overhead": {"fps": FPS}}})
    scene.cameras = [c for c in scene.cameras if c.robot is None]  # the front one is unused
    return World(scene, seed=0)


def nav_for(world: World, **params: object) -> OverheadNav:
    """The behaviour with the overhead camera's calibration, as the runner sets it up."""
    spec = next(c for c in world.scene.cameras if c.name == "overhead")
    return OverheadNav(camera=spec.model, T_world_cam=spec.pose, **params)


def obs_of(sim: SimObservation) -> Observation:
    return Observation(t=sim.time, odometry=sim.odometry, image=sim.images["overhead"])


def test_registry_params_and_bad_input() -> None:
    b = make_behavior("overhead_nav", margin="0.06", bounds="-1,-0.75,1,0.75")
    assert isinstance(b, OverheadNav) and b.params.margin == 0.06
    assert b.state == "PLAN" and b.contract.needs_image and b.contract.camera == "fixed"
    with pytest.raises(MarkerServoError, match="must differ"):
        make_behavior("overhead-nav", robot_id=1)
    with pytest.raises(MarkerServoError, match="bounds"):
        make_behavior("overhead-nav", bounds="1,0,0,1")
    with pytest.raises(MarkerServoError, match=r"Observation\.image"):
        make_behavior("overhead-nav").step(Observation(t=0.0))
    with pytest.raises(MarkerServoError, match="calibration"):
        make_behavior("overhead-nav").step(
            Observation(t=0.0, image=np.zeros((480, 640, 3), np.uint8))
        )


def test_plans_on_the_first_frame_to_the_target_marker() -> None:
    world = default_world()
    b = nav_for(world)
    cmd = b.step(obs_of(world.step(Command.stop())))
    assert b.state == "FOLLOW", b.reason
    assert b.plan is not None and b.plan.ok
    truth = world.truth()
    T_target = truth.marker_poses[1]
    end = b.plan.waypoints_ground[-1]
    assert np.hypot(*(end - T_target[:2, 3])) < 0.01  # the target's floor position
    assert abs(b.target_pose.theta - math.pi / 2) < math.radians(3)  # its heading (90 deg)
    r = truth.robots["tb3"]
    assert np.hypot(b.robot_pose.x - r.x, b.robot_pose.y - r.y) < 0.01  # the base, not the marker
    # The seed's controller: turn on the spot first (v = 0), within the TurtleBot3's limit.
    assert cmd.v == 0.0 and 0 < abs(cmd.w) <= 2.84
    assert b.plan.length_m > np.hypot(*(end - [r.x, r.y]))  # around the boxes
    img = b.map_image()
    assert img is not None and img.ndim == 3 and max(img.shape[:2]) == 960


def test_map_zoom_keeps_floor_points_on_their_pixels() -> None:
    world = default_world()
    b = nav_for(world)
    b.step(obs_of(world.step(Command.stop())))
    arena = b.arena
    assert arena is not None and arena.ground is not None
    zoomed, plan = zoom_to_grid(arena, b.plan, 960)
    assert max(zoomed.image.shape[:2]) == 960 and zoomed.grid is not None
    # The red boxes' centres (top faces) look red in both images.
    for box in world.scene.obstacles:
        xy = np.array([box.center])
        for a in (arena, zoomed):
            u, v = np.round(arena.ground.ground_to_pixel(xy, a.camera, box.size[2])[0]).astype(int)
            bgr = a.image[v, u].astype(int)
            assert bgr[2] > 150 and bgr[0] < 90 and bgr[1] < 90, (box.name, bgr)
    assert plan is not None and plan.ok
    px = arena.ground.ground_to_pixel(plan.waypoints_ground, zoomed.camera)
    assert np.allclose(plan.waypoints_px, px)


@pytest.mark.parametrize(("hidden", "reason"), [(0, "robot marker 0"), (1, "target marker 1")])
def test_a_hidden_marker_holds_still_then_fails(hidden: int, reason: str) -> None:
    world = default_world()
    world.set_marker_visible(hidden, False)
    b = nav_for(world)
    cmds = []
    while not b.done and world.time < 5.0:
        cmds.append(b.step(obs_of(world.step(Command.stop()))))
    assert b.state == "FAILED"
    assert b.reason == f"{reason} not visible for 2.0 s"
    assert 2.0 <= world.time <= 2.0 + 1.5 / FPS
    assert all(c == Command.stop() for c in cmds)


def test_robot_lost_while_following_stops_and_fails() -> None:
    world = default_world()
    b = nav_for(world, visibility_timeout=1.0)
    b.step(obs_of(world.step(Command.stop())))
    assert b.state == "FOLLOW"
    world.set_marker_visible(0, False)
    cmds = []
    while not b.done and world.time < 3.0:
        cmds.append(b.step(obs_of(world.step(Command.stop()))))
    assert b.reason == "robot marker 0 not visible for 1.0 s"
    assert all(c == Command.stop() for c in cmds)


def test_no_path_fails_on_the_first_frame() -> None:
    world = World(wall_layout(3).scene(overhead_fps=FPS), seed=0)
    b = nav_for(world)
    b.step(obs_of(world.step(Command.stop())))
    assert b.state == "FAILED" and b.done and not b.success
    assert b.reason.startswith("no path from robot to target")


def test_leaving_the_corridor_replans_from_where_the_robot_is() -> None:
    world = default_world()
    b = nav_for(world)
    b.step(obs_of(world.step(Command.stop())))
    first = b.plan
    assert first is not None and first.ok
    # Pushed sideways off the line to its first way point (as wheel slip would).
    r = world.truth().robots["tb3"]
    d = first.waypoints_ground[0] - [r.x, r.y]
    side = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    world.set_robot_pose("tb3", r.x + 0.06 * side[0], r.y + 0.06 * side[1], r.theta)
    b.step(obs_of(world.step(Command.stop())))
    whys = [t.why for t in b.transitions if t.to_state == "PLAN"]
    assert b.replans == 1 and len(whys) == 1 and "left its corridor" in whys[0]
    assert b.state == "FOLLOW" and b.plan is not first
    assert b.first_plan is first  # planned_path_length_m reports the first plan
    start = b.planned_path_start()
    assert np.hypot(*(start - [r.x + 0.06 * side[0], r.y + 0.06 * side[1]])) < 0.01


def test_a_box_moved_onto_the_path_triggers_a_replan_around_it() -> None:
    free = ArenaLayout((-0.6, -0.3, 0.0), (0.6, 0.3, 0.0), ())
    world = World(free.scene(overhead_fps=FPS), seed=0)
    b = nav_for(world, obstacle_check_s=0.5)
    b.step(obs_of(world.step(Command.stop())))
    assert b.plan is not None and len(b.plan.waypoints_ground) == 1  # straight there
    # Same arena, a box now sits in the middle of the line (the robot has not moved).
    box = Box(0.0, 0.0, 0.2, 0.2)
    moved = World(ArenaLayout(free.start, free.target, (box,)).scene(overhead_fps=FPS), seed=0)
    while b.replans == 0 and moved.time < 2.0:
        b.step(obs_of(moved.step(Command.stop())))
    assert b.replans == 1, b.transitions
    assert "obstacles moved" in next(t.why for t in b.transitions if t.to_state == "PLAN")
    path = np.vstack([b.planned_path_start(), b.plan.waypoints_ground])
    gap = min(distance_to_segment(np.zeros(2), a, c) for a, c in itertools.pairwise(path))
    assert gap > 0.1 + 0.105  # the box's half size + the robot's radius


def test_distance_to_segment() -> None:
    a, c = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    assert distance_to_segment(np.array([0.5, 0.2]), a, c) == pytest.approx(0.2)
    assert distance_to_segment(np.array([-0.3, 0.4]), a, c) == pytest.approx(0.5)
    assert distance_to_segment(np.array([2.0, 0.0]), a, a) == pytest.approx(2.0)
