"""Pixel <-> floor mapping through the camera model (pinhole and fisheye), floor from markers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError
from markerservo.markers import Detection
from markerservo.planning import GroundPlane
from markerservo.planning.synthetic import downward_camera_pose
from markerservo.pose import MarkerPose, inv, marker_object_points, rot_x, rot_z, se3

PINHOLE = CameraModel.from_fov(1280, 960, 80)
FISHEYE = CameraModel(
    np.array([[600.0, 0, 639.5], [0, 600.0, 479.5], [0, 0, 1]]),
    [-0.03, 0.01, -0.004, 0.001],
    1280,
    960,
    "fisheye",
)
CAMERAS = {"pinhole": PINHOLE, "fisheye": FISHEYE}


@pytest.mark.parametrize("name", list(CAMERAS))
@pytest.mark.parametrize("tilt", [0.0, 0.25])
@pytest.mark.parametrize("height", [0.0, 0.2])
def test_pixel_ground_round_trip(name: str, tilt: float, height: float) -> None:
    cam = CAMERAS[name]
    ground = GroundPlane.from_T_world_cam(downward_camera_pose(0.3, -0.2, 2.5, yaw=0.4, tilt=tilt))
    rng = np.random.default_rng(2)
    px = np.column_stack([rng.uniform(50, 1230, 200), rng.uniform(50, 910, 200)])
    xy = ground.pixel_to_ground(px, cam, height)
    assert np.all(np.isfinite(xy))
    back = ground.ground_to_pixel(xy, cam, height)
    assert np.allclose(back, px, atol=1e-6)
    # ... and the other way round, in metres.
    floor = np.column_stack([rng.uniform(-1, 1, 100), rng.uniform(-1, 1, 100)])
    again = ground.pixel_to_ground(ground.ground_to_pixel(floor, cam, height), cam, height)
    assert np.max(np.abs(again - floor)) < 1e-6


def test_straight_down_camera_maps_the_principal_point_below_it() -> None:
    ground = GroundPlane.from_T_world_cam(downward_camera_pose(0.5, 0.25, 2.0))
    xy = ground.pixel_to_ground(np.array([[PINHOLE.cx, PINHOLE.cy]]), PINHOLE)
    assert np.allclose(xy, [[0.5, 0.25]], atol=1e-12)
    assert ground.camera_height == pytest.approx(2.0)
    # One pixel covers height / f metres of floor below the camera.
    assert ground.metres_per_pixel((PINHOLE.cx, PINHOLE.cy), PINHOLE) == pytest.approx(
        2.0 / PINHOLE.fx, rel=1e-6
    )
    # The image's up direction is world +y, right is world +x.
    right_up = ground.pixel_to_ground(np.array([[PINHOLE.cx + 100, PINHOLE.cy - 100]]), PINHOLE)
    assert right_up[0, 0] > 0.5 and right_up[0, 1] > 0.25


def test_a_raised_plane_shifts_towards_the_nadir() -> None:
    ground = GroundPlane.from_T_world_cam(downward_camera_pose(0, 0, 2.0))
    px = np.array([[PINHOLE.cx + 300, PINHOLE.cy]])
    floor = ground.pixel_to_ground(px, PINHOLE, 0.0)
    top = ground.pixel_to_ground(px, PINHOLE, 0.2)
    # Similar triangles: the point at 0.2 m is seen along the same ray, 10 % closer in.
    assert top[0, 0] == pytest.approx(floor[0, 0] * (2.0 - 0.2) / 2.0)


def test_floor_from_one_marker_is_its_pose() -> None:
    T_world_cam = downward_camera_pose(0.0, 0.0, 2.0, tilt=0.1)
    T_world_marker = se3(rot_z(0.7), [0.4, -0.3, 0.0])
    T_cam_marker = inv(T_world_cam) @ T_world_marker
    det = Detection(1, "DICT_5X5_250", np.zeros((4, 2)))
    ground = GroundPlane.from_markers([MarkerPose(det, 0.15, T_cam_marker, 0.1)])
    # A floor point known in the world lands at its marker-frame coordinates.
    p_world = np.array([1.0, 0.5, 0.0, 1.0])
    expected = (inv(T_world_marker) @ p_world)[:2]
    px = PINHOLE.project((inv(T_world_cam) @ p_world)[None, :3])
    assert np.allclose(ground.pixel_to_ground(px, PINHOLE), [expected], atol=1e-9)


def test_floor_from_several_markers_averages_their_plane() -> None:
    T_world_cam = downward_camera_pose(0.0, 0.0, 2.0)
    poses = []
    for k, (x, y, tilt) in enumerate([(0.5, 0.5, 0.02), (-0.5, 0.4, -0.02), (0.0, -0.6, 0.0)]):
        T = se3(rot_x(tilt) @ rot_z(0.3 * k), [x, y, 0.0])
        det = Detection(k + 1, "DICT_5X5_250", np.zeros((4, 2)))
        poses.append(MarkerPose(det, 0.15, inv(T_world_cam) @ T, 0.1))
    ground = GroundPlane.from_markers(poses)
    assert ground.camera_height == pytest.approx(2.0, abs=1e-9)
    assert math.degrees(math.acos(abs(ground.normal_cam @ [0, 0, -1.0]))) < 0.1


def test_bad_floor_inputs_are_user_errors() -> None:
    with pytest.raises(MarkerServoError, match="no floor marker"):
        GroundPlane.from_markers([])
    with pytest.raises(MarkerServoError, match="not above the floor"):
        GroundPlane(se3(np.eye(3), [0, 0, 2.0]))  # floor z points away from the camera
    with pytest.raises(MarkerServoError, match="4x4"):
        GroundPlane(np.eye(3))


@pytest.mark.parametrize("name", list(CAMERAS))
def test_refine_recovers_the_floor_from_two_flat_markers(name: str) -> None:
    cam = CAMERAS[name]
    T_world_cam = downward_camera_pose(0.1, 0.0, 2.0, tilt=0.05)
    truth = GroundPlane.from_T_world_cam(T_world_cam)

    markers = [(0.8, 0.5, 0.4, 0.0, 0.15), (-0.7, -0.4, -1.0, 0.19, 0.15)]  # x y yaw z size
    corners = [
        truth.ground_to_pixel((marker_object_points(s) @ rot_z(yaw).T)[:, :2] + [x, y], cam, z)
        for x, y, yaw, z, s in markers
    ]
    # Start 3 degrees off and 10 % too far, as one small marker's PnP might.
    wrong = GroundPlane(truth.T_cam_floor @ se3(rot_x(0.05), [0.0, 0.0, -0.2]))
    fixed = wrong.refine(corners, [m[4] for m in markers], [m[3] for m in markers], cam)
    assert fixed.camera_height == pytest.approx(2.0, abs=1e-6)
    assert float(fixed.normal_cam @ truth.normal_cam) == pytest.approx(1.0, abs=1e-10)
    # The frame is re-anchored on the first marker: its centre is the origin.
    first = fixed.ground_to_pixel(np.zeros((1, 2)), cam, 0.0)
    assert np.allclose(first, corners[0].mean(axis=0), atol=0.5)
    # With a single marker there is nothing to add: the plane is returned as it was.
    assert wrong.refine(corners[:1], [0.15], [0.0], cam) is wrong
