"""Overhead mapping and planning on rendered images whose ground truth is exact (seed 002)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
import pytest

from markerservo.camera import CameraModel
from markerservo.planning import (
    GroundPlane,
    HSVThresholds,
    OverheadMapper,
    draw_map,
    hsv_mask,
    obstacle_mask,
)
from markerservo.planning.synthetic import (
    Box,
    Disc,
    FlatMarker,
    OverheadScene,
    downward_camera_pose,
    render_overhead,
)
from markerservo.pose import wrap_angle

W, H = 800, 600
PINHOLE = CameraModel.from_fov(W, H, 80)
FISHEYE = CameraModel(
    np.array([[380.0, 0, 399.5], [0, 380.0, 299.5], [0, 0, 1]]),
    [-0.02, 0.004, 0, 0],
    W,
    H,
    "fisheye",
)
CAMERAS = {"pinhole": PINHOLE, "fisheye": FISHEYE}
T_WORLD_CAM = downward_camera_pose(0.0, 0.0, 2.2, yaw=0.1)
GROUND = GroundPlane.from_T_world_cam(T_WORLD_CAM)
ROBOT = (-1.0, -0.45, 0.6)  # x, y, heading
TARGET = (1.05, 0.5, -2.0)
MARKER_H = 0.192
BOXES = (Box(0.0, 0.1, 0.3, 1.0), Box(0.55, -0.55, 0.35, 0.3, yaw=0.4))


def _scene(
    boxes: Sequence[Box] = BOXES,
    robot: tuple[float, float, float] | None = ROBOT,
    target: tuple[float, float, float] | None = TARGET,
) -> OverheadScene:
    markers, discs = [], []
    if robot is not None:
        # A red-ish robot body: it must never be taken for an obstacle.
        discs.append(Disc(robot[0], robot[1], 0.105, MARKER_H, color=(50, 50, 180)))
        markers.append(FlatMarker(0, robot[0], robot[1], robot[2], 0.15, z=MARKER_H))
    if target is not None:
        markers.append(FlatMarker(1, target[0], target[1], target[2], 0.15))
    return OverheadScene(boxes=boxes, markers=markers, discs=discs, noise_sigma=2.0, seed=1)


_CACHE: dict[tuple[object, ...], np.ndarray] = {}


def _image(camera: str, **kw: object) -> np.ndarray:
    key = (camera, *sorted(kw.items()))
    if key not in _CACHE:
        _CACHE[key] = render_overhead(_scene(**kw), CAMERAS[camera], GROUND)  # type: ignore[arg-type]
    return _CACHE[key]


def _mapper(camera: str, **kw: object) -> OverheadMapper:
    # The synthetic robot's marker sits at its centre (the mapper's default is the Burger's).
    args: dict[str, object] = {
        "ground": GROUND,
        "robot_marker_height": MARKER_H,
        "robot_marker_offset": (0.0, 0.0),
    }
    args.update(kw)
    return OverheadMapper(CAMERAS[camera], **args)  # type: ignore[arg-type]


def _rect_distance(p: np.ndarray, box: Box) -> float:
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    d = p - [box.x, box.y]
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
    q = np.maximum(np.abs(local) - [box.sx / 2, box.sy / 2], 0.0)
    return float(np.hypot(*q))


@pytest.mark.parametrize("camera", list(CAMERAS))
def test_robot_and_target_poses_on_the_floor(camera: str) -> None:
    arena = _mapper(camera).build(_image(camera))
    assert arena.robot is not None and arena.target is not None
    for pose, truth in ((arena.robot, ROBOT), (arena.target, TARGET)):
        assert math.hypot(pose.x - truth[0], pose.y - truth[1]) < 0.005
        assert abs(wrap_angle(pose.theta - truth[2])) < math.radians(2.0)
        assert pose.size_m == pytest.approx(0.15, abs=0.006)


@pytest.mark.parametrize("camera", list(CAMERAS))
@pytest.mark.parametrize("cell", ["px", "m"])
def test_obstacles_found_and_robot_target_never_obstacles(camera: str, cell: str) -> None:
    kw: dict[str, object] = {"cell_m": 0.05} if cell == "m" else {"cell_px": 20}
    arena = _mapper(camera, **kw).build(_image(camera))
    grid = arena.grid
    assert grid is not None
    for box in BOXES:
        assert grid.occupied[tuple(grid.ground_to_cell([[box.x, box.y]])[0])]
    centres = grid.cell_to_ground(np.argwhere(np.ones(grid.shape, bool)))
    occ = grid.occupied.ravel()
    far = np.array([min(_rect_distance(p, b) for b in BOXES) > 0.25 for p in centres])
    seen = ~grid.unknown.ravel()
    assert not np.any(occ & far & seen)  # nothing away from the boxes is an obstacle
    # The red-ish robot body and the target are free.
    for xy in (ROBOT[:2], TARGET[:2]):
        near = np.linalg.norm(centres - xy, axis=1) < 0.12
        assert near.any() and not np.any(occ & near)


@pytest.mark.parametrize("camera", list(CAMERAS))
@pytest.mark.parametrize("cell", ["px", "m"])
def test_plan_avoids_inflated_obstacles(camera: str, cell: str) -> None:
    kw: dict[str, object] = {"cell_m": 0.05} if cell == "m" else {"cell_px": 20}
    mapper = _mapper(camera, **kw)
    arena = mapper.build(_image(camera))
    plan = mapper.plan(arena)
    assert plan.ok, plan.reason
    assert np.allclose(plan.waypoints_ground[-1], TARGET[:2], atol=0.005)
    # Line-of-sight shortening leaves few way points.
    assert len(plan.waypoint_cells) <= 6 < len(plan.path_cells)
    pts = np.vstack([[ROBOT[:2]], plan.waypoints_ground])
    samples = np.vstack(
        [a + (b - a) * t for a, b in itertools.pairwise(pts) for t in np.linspace(0, 1, 50)]
    )
    clearance = min(_rect_distance(p, b) for p in samples for b in BOXES)
    assert clearance >= mapper.robot_radius
    # Pixels and metres describe the same points.
    back = GROUND.pixel_to_ground(plan.waypoints_px, arena.camera)
    assert np.allclose(back, plan.waypoints_ground, atol=1e-6)
    assert plan.length_m >= math.dist(ROBOT[:2], TARGET[:2])
    img = draw_map(arena, plan, driven_path=pts)
    assert img.shape == arena.image.shape and not np.array_equal(img, arena.image)


def test_wall_across_the_arena_fails_with_the_reason() -> None:
    wall = (*BOXES, Box(0.0, 1.1, 0.3, 1.2), Box(0.0, -0.9, 0.3, 1.2))
    mapper = _mapper("pinhole", cell_m=0.05)
    plan = mapper.plan(mapper.build(_image("pinhole", boxes=wall)))
    assert not plan.ok
    assert plan.reason.startswith("no path from robot to target")
    assert len(plan.waypoints_ground) == 0


def test_target_next_to_a_box_is_inside_the_inflated_obstacle() -> None:
    # 13 cm from the box's side that faces the camera's nadir (< radius + margin = 15.5 cm).
    target = (0.55 - 0.175 - 0.13, -0.55, 0.0)
    boxes = (Box(0.55, -0.55, 0.35, 0.3),)
    mapper = _mapper("pinhole", cell_m=0.05)
    plan = mapper.plan(mapper.build(_image("pinhole", boxes=boxes, target=target)))
    assert not plan.ok and plan.reason.startswith("target inside an obstacle")


@pytest.mark.parametrize("ground", [GROUND, None])
def test_missing_markers_give_the_reason(ground: GroundPlane | None) -> None:
    mapper = _mapper("pinhole", ground=ground)
    no_target = mapper.plan(mapper.build(_image("pinhole", target=None)))
    assert not no_target.ok and no_target.reason == "target marker 1 not visible"
    no_robot = mapper.plan(mapper.build(_image("pinhole", robot=None)))
    assert not no_robot.ok and no_robot.reason == "robot marker 0 not visible"
    assert mapper.robot_pose(_image("pinhole", robot=None)) is None


@pytest.mark.parametrize("camera", list(CAMERAS))
def test_floor_estimated_from_the_target_marker(camera: str) -> None:
    mapper = _mapper(camera, ground=None, cell_m=0.05)
    arena = mapper.build(_image(camera))
    assert arena.robot is not None and arena.target is not None and arena.ground is not None
    # Target (floor) and robot (top plate) markers fitted together: the height is close.
    assert arena.ground.camera_height == pytest.approx(2.2, rel=0.02)
    # The floor frame is the target's: compare the robot in the target frame.
    c, s = math.cos(TARGET[2]), math.sin(TARGET[2])
    d = np.subtract(ROBOT[:2], TARGET[:2])
    expected = (c * d[0] + s * d[1], -s * d[0] + c * d[1])
    assert math.hypot(arena.robot.x - expected[0], arena.robot.y - expected[1]) < 0.03
    assert abs(wrap_angle(arena.robot.theta - (ROBOT[2] - TARGET[2]))) < math.radians(3)
    assert abs(arena.target.x) < 5e-3 and abs(arena.target.y) < 5e-3
    plan = mapper.plan(arena)
    assert plan.ok, plan.reason


@pytest.mark.parametrize("camera", list(CAMERAS))
def test_robot_pose_per_frame_matches_the_map(camera: str) -> None:
    mapper = _mapper(camera)
    pose = mapper.robot_pose(_image(camera))
    assert pose is not None
    assert math.hypot(pose.x - ROBOT[0], pose.y - ROBOT[1]) < 0.005


def test_red_hue_wraps_through_zero() -> None:
    import cv2

    hsv = np.zeros((10, 40, 3), np.uint8)
    hsv[:, :, 1:] = 220
    hsv[:, 0:10, 0] = 2
    hsv[:, 10:20, 0] = 178
    hsv[:, 20:30, 0] = 90  # cyan: not red
    hsv[:, 30:40, 0] = 2
    hsv[:, 30:40, 1] = 40  # washed out: not red
    bgr = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)
    mask = hsv_mask(bgr) > 0
    assert mask[:, 0:20].all() and not mask[:, 20:40].any()
    wrapped = HSVThresholds.parse("h=170-10,s=100,v=60")
    assert wrapped.hue_ranges() == [(170, 180), (0, 10)]
    assert np.array_equal(hsv_mask(bgr, wrapped), hsv_mask(bgr))
    low_only = HSVThresholds(hue=((0, 10),))
    assert not (hsv_mask(bgr, low_only)[:, 10:20] > 0).any()


def test_obstacle_mask_cleans_specks_and_respects_exclusions() -> None:
    img = np.full((100, 100, 3), 150, np.uint8)
    img[20:60, 20:60] = (30, 30, 200)
    img[80, 80] = (30, 30, 200)  # a speck
    mask = obstacle_mask(img, exclude_polygons=[np.array([[20, 20], [40, 20], [40, 40], [20, 40]])])
    assert mask[50, 50] == 255 and mask[80, 80] == 0
    assert mask[30, 30] == 0  # excluded polygon


def test_robot_marker_offset_moves_the_base_not_the_heading() -> None:
    plain = _mapper("pinhole").robot_pose(_image("pinhole"))
    shifted = _mapper("pinhole", robot_marker_offset=(-0.032, 0.01)).robot_pose(_image("pinhole"))
    assert plain is not None and shifted is not None
    assert shifted.theta == plain.theta
    c, s = math.cos(plain.theta), math.sin(plain.theta)
    # base = marker - R(theta) offset: 3.2 cm ahead of the marker, 1 cm to its right.
    assert shifted.x == pytest.approx(plain.x + 0.032 * c + 0.01 * s)
    assert shifted.y == pytest.approx(plain.y + 0.032 * s - 0.01 * c)


def test_robot_starting_close_to_a_box_can_back_away() -> None:
    robot = (-0.28, -0.2, 0.0)  # 13 cm from the box's side: inside radius + margin
    mapper = _mapper("pinhole", cell_m=0.05)
    plan = mapper.plan(mapper.build(_image("pinhole", robot=robot)))
    assert plan.ok, plan.reason
    assert any("robot starts" in n for n in plan.notes)
    assert np.allclose(plan.waypoints_ground[-1], TARGET[:2], atol=0.005)
