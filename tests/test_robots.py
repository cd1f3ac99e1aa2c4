"""``markerservo.robots`` is the one source of each robot's figures: the Limiter, the
simulator, the behaviours, the planner and ``markerservo plan`` all read it."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
import typer

from markerservo.behaviors import OverheadNavParams, PickAndFollowParams
from markerservo.cli import app
from markerservo.cli.plan import _floats, _parse_cell
from markerservo.control.chase import ChaseParams
from markerservo.control.limits import TURTLEBOT3_BURGER, limits_for
from markerservo.control.waypoint import WaypointParams
from markerservo.errors import MarkerServoError
from markerservo.messages import Command
from markerservo.planning import OverheadMapper
from markerservo.planning.grid import DEFAULT_INFLATION_M
from markerservo.planning.synthetic import Disc
from markerservo.robots import ROBOTS, RobotFootprint, robot_spec
from markerservo.sim.arenas import NAV_INFLATION_M
from markerservo.sim.robots import ROBOT_MODELS, robot_model
from markerservo.sim.scene import load_scene
from markerservo.sim.world import World

TB3 = ROBOTS["turtlebot3_burger"]
EP = ROBOTS["robomaster_ep"]
THYMIO = ROBOTS["thymio"]


def test_registry_holds_the_published_figures() -> None:
    assert set(ROBOTS) == {"turtlebot3_burger", "turtlebot3_waffle_pi", "robomaster_ep", "thymio"}
    assert all(spec.type == key for key, spec in ROBOTS.items())
    # ROBOTIS e-Manual (Burger): 0.22 m/s, 2.84 rad/s, 138 x 178 x 192 mm; Nav2 radius.
    assert (TB3.limits.v_max, TB3.limits.w_max) == (0.22, 2.84)
    assert (TB3.firmware.v_max, TB3.firmware.w_max) == (0.22, 2.84)
    assert TB3.footprint == RobotFootprint(radius=0.105) and TB3.body.size[2] == 0.192
    assert TB3.marker_mount().offset == (-0.032, 0.0) and TB3.marker_mount().height == 0.193
    # ROBOTIS e-Manual (Waffle Pi): 0.26 m/s, 1.82 rad/s; Nav2 radius 0.22; URDF camera.
    waffle = ROBOTS["turtlebot3_waffle_pi"]
    assert (waffle.limits.v_max, waffle.limits.w_max) == (0.26, 1.82)
    assert waffle.footprint == RobotFootprint(radius=0.22)
    assert waffle.camera_mount().pose == pytest.approx((0.076, 0.0, 0.093, 0.0, 0.0, 0.0))
    assert robot_spec("waffle-pi") is waffle
    # DJI: 3.5 m/s forward, 2.8 m/s sideways, 600 deg/s; 320 x 240 mm.
    assert (EP.firmware.v_max, EP.firmware.vy_max) == (3.5, 2.8)
    assert EP.firmware.w_max == pytest.approx(math.radians(600))
    assert EP.footprint.half_extents == (0.16, 0.12) and EP.holonomic
    assert THYMIO.limits is THYMIO.firmware and THYMIO.limits.v_max == 0.14
    assert robot_spec("TurtleBot3") is TB3 and robot_spec("robomaster-ep") is EP
    with pytest.raises(MarkerServoError, match="valid types"):
        robot_spec("roomba")
    with pytest.raises(MarkerServoError, match="no gripper"):
        TB3.gripper_spec()


@pytest.mark.parametrize(
    ("name", "key"),
    [
        ("turtlebot3_burger", "turtlebot3_burger"),
        ("TurtleBot3", "turtlebot3_burger"),
        ("burger", "turtlebot3_burger"),
        ("robomaster", "robomaster_ep"),
        ("robomaster-ep", "robomaster_ep"),
        ("thymio", "thymio"),
    ],
)
def test_limits_for_is_the_registry_entry(name: str, key: str) -> None:
    assert limits_for(name) is ROBOTS[key].limits
    assert TURTLEBOT3_BURGER is TB3.limits


def test_limits_for_reads_the_registry_at_each_call(monkeypatch: pytest.MonkeyPatch) -> None:
    slow = dataclasses.replace(TB3.limits, v_max=0.1)
    monkeypatch.setitem(ROBOTS, "turtlebot3_burger", dataclasses.replace(TB3, limits=slow))
    assert limits_for("turtlebot3") is slow


@pytest.mark.parametrize("key", sorted(ROBOTS))
def test_sim_models_are_built_from_the_registry(key: str) -> None:
    spec, model = ROBOTS[key], robot_model(key)
    fw = spec.firmware
    assert (model.v_max, model.vy_max, model.w_max) == (fw.v_max, fw.vy_max, fw.w_max)
    assert (model.a_max, model.ay_max, model.alpha_max) == (fw.a_max, fw.ay_max, fw.alpha_max)
    assert model.holonomic == fw.holonomic
    assert model.footprint_radius == spec.footprint.radius
    if not spec.footprint.circular:
        assert (model.footprint_length, model.footprint_width) == (
            spec.footprint.length,
            spec.footprint.width,
        )
    assert (model.body_size, model.body_offset) == (spec.body.size, spec.body.offset)
    assert model.gripper == (spec.gripper is not None)
    if spec.gripper is not None:
        g = spec.gripper
        assert (model.jaw_x, model.jaw_half_width, model.jaw_z) == (
            g.jaw_x,
            g.jaw_half_width,
            g.jaw_z,
        )
        assert model.gripper_time == g.close_time
    assert ROBOT_MODELS[key] == model and set(ROBOT_MODELS) == set(ROBOTS)


def test_a_changed_registry_value_reaches_a_fresh_world(monkeypatch: pytest.MonkeyPatch) -> None:
    before = World.from_scene("chase")
    assert before.robot("tb3").model.footprint_radius == TB3.footprint.radius
    assert before.robot("tb3").footprint().radius == TB3.footprint.radius
    changed = dataclasses.replace(
        TB3,
        firmware=dataclasses.replace(TB3.firmware, v_max=0.1),
        footprint=RobotFootprint(radius=0.2),
        camera=dataclasses.replace(TB3.camera_mount(), z=0.3),
    )
    monkeypatch.setitem(ROBOTS, "turtlebot3_burger", changed)
    world = World.from_scene("chase")
    r = world.robot("tb3")
    assert r.model.v_max == 0.1 and r.footprint().radius == 0.2
    assert world.camera_pose("front")[2, 3] == pytest.approx(0.3)  # the scene gives no mount
    world.step(Command(1.0, 0.0, 0.0))
    assert r.v <= 0.1
    # the world made before keeps its own figures
    assert before.robot("tb3").model.v_max == 0.22


def test_scenes_take_the_camera_and_marker_mounts_from_the_registry() -> None:
    chase = World.from_scene("chase")
    assert np.array_equal(chase.cameras["front"].T_base_cam, TB3.camera_mount().T_base_cam())
    arena = World.from_scene("overhead_arena")
    T0 = arena.marker_poses()[0]  # the robot starts at (-0.7, -0.45), heading 0
    mk = TB3.marker_mount()
    assert T0[:3, 3] == pytest.approx([-0.7 + mk.x, -0.45 + mk.y, mk.z])
    assert T0[:3, 0] == pytest.approx([1.0, 0.0, 0.0])  # flat, x axis forward
    pick = World.from_scene("robomaster_pick")
    T_arm = pick.camera_pose("arm")
    assert T_arm[:3, 3] == pytest.approx([-0.4 + EP.camera_mount().x, 0.0, EP.camera_mount().z])
    T74 = pick.marker_poses()[74]  # the Thymio starts at (-0.2, 0.75) facing +y
    th = THYMIO.marker_mount()
    assert T74[:3, 3] == pytest.approx([-0.2 - th.y, 0.75 + th.x, th.z])
    assert T74[:3, 2] == pytest.approx([0.0, -1.0, 0.0])  # the face looks back


def test_an_explicit_mount_still_wins_and_a_missing_default_is_an_error() -> None:
    scene = load_scene("chase", {"cameras": {"front": {"mount": {"x": 0.1, "z": 0.2}}}})
    assert scene.cameras[0].pose[:3, 3] == pytest.approx([0.1, 0.0, 0.2])
    bad = {"markers": [{"id": 3, "size": 0.05, "mount": {"robot": "robomaster"}}]}
    with pytest.raises(MarkerServoError, match="robomaster_ep has no default marker mount"):
        load_scene("robomaster_pick", bad)


def test_behaviour_and_controller_defaults_are_the_robots() -> None:
    nav = OverheadNavParams()
    assert nav.robot_radius == TB3.footprint.radius
    assert nav.robot_marker_offset == TB3.marker_mount().offset
    assert nav.robot_marker_height == TB3.marker_mount().height
    assert (nav.v_max, nav.w_max) == (TB3.limits.v_max, TB3.limits.w_max)
    for p in (ChaseParams(), WaypointParams()):
        assert (p.v_max, p.w_max) == (TB3.limits.v_max, TB3.limits.w_max)
    pick = PickAndFollowParams()
    g = EP.gripper_spec()
    assert pick.tool_offset == g.tool_in_camera and pick.holonomic == EP.holonomic
    assert pick.release_open_time == g.close_time
    assert NAV_INFLATION_M == nav.robot_radius + nav.margin == 0.155


def test_planning_defaults_are_the_robots() -> None:
    from markerservo.camera import CameraModel

    m = OverheadMapper(CameraModel.from_fov(64, 48, 80))
    assert m.robot_radius == TB3.footprint.radius
    assert m.robot_marker_height == TB3.marker_mount().height
    assert m.robot_marker_offset == TB3.marker_mount().offset
    assert (Disc(0, 0).radius, Disc(0, 0).height) == (TB3.footprint.radius, TB3.body.size[2])
    assert DEFAULT_INFLATION_M == m.inflation_m == TB3.footprint.radius + m.margin


def _plan_defaults() -> dict[str, Any]:
    cmd = typer.main.get_command(app)
    plan = cmd.commands["plan"]  # type: ignore[attr-defined]
    return {p.name: p.default for p in plan.params}


def test_plan_cli_defaults_are_overhead_navs() -> None:
    d, nav = _plan_defaults(), OverheadNavParams()
    assert _parse_cell(d["cell"]) == (None, nav.cell_m)  # metric 2.5 cm cells
    assert _parse_cell(f"{nav.cell_px}px") == (40, None)  # the seed's cells, as an option
    assert (d["robot_id"], d["target_id"]) == (nav.robot_id, nav.target_id)
    assert float(d["marker_size"]) == nav.marker_size and d["dictionary"] == nav.dictionary
    assert (d["robot_radius"], d["margin"]) == (nav.robot_radius, nav.margin)
    assert d["robot_marker_height"] == nav.robot_marker_height
    assert _floats(d["robot_marker_offset"], 2, "", "") == nav.robot_marker_offset
    assert d["hsv"] == nav.hsv


def test_the_servo_nodes_camera_default_is_the_burgers_mount() -> None:
    from markerservo.ros.servo_core import ServoConfig

    cfg = ServoConfig()
    assert tuple(cfg.camera_pose) == TB3.camera_mount().pose
    assert limits_for(cfg.robot_type) is TB3.limits
    assert np.allclose(cfg.T_base_cam(), TB3.camera_mount().T_base_cam())
