"""The error types: each a MarkerServoError, raised by the part that failed, messages as before;
plan failures carry a PlanFailure that callers decide on instead of the message text."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest
import yaml

from markerservo.camera import CameraModel
from markerservo.camera_files import load_camera
from markerservo.errors import (
    CameraFileError,
    DetectionError,
    GeometryError,
    MarkerServoError,
    ParameterError,
    PlanFailure,
    PlanningError,
    SceneError,
)
from markerservo.markers import Detection, canonical_dictionary_name
from markerservo.planning import GroundPlane, OverheadMapper, PlanResult
from markerservo.planning.synthetic import (
    Box,
    FlatMarker,
    OverheadScene,
    downward_camera_pose,
    render_overhead,
)
from markerservo.pose import estimate_pose
from markerservo.sim.scene import load_scene

SUBCLASSES = [CameraFileError, SceneError, ParameterError, DetectionError, GeometryError]


@pytest.mark.parametrize("cls", [*SUBCLASSES, PlanningError])
def test_every_kind_is_a_markerservo_error(cls: type[MarkerServoError]) -> None:
    assert issubclass(cls, MarkerServoError)
    exc = PlanningError("why", PlanFailure.NO_PATH) if cls is PlanningError else cls("why")
    with pytest.raises(MarkerServoError, match=r"^why$"):
        raise exc
    back = pickle.loads(pickle.dumps(exc))  # e.g. across worker processes
    assert type(back) is cls and str(back) == "why"


def test_planning_error_carries_its_failure() -> None:
    exc = PlanningError("no path from robot to target", PlanFailure.NO_PATH)
    assert exc.failure is PlanFailure.NO_PATH
    assert pickle.loads(pickle.dumps(exc)).failure is PlanFailure.NO_PATH


# --- calibration files --------------------------------------------------------------------
K = np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]])


def test_malformed_calibration_file_is_a_camera_file_error(tmp_path: Path) -> None:
    good = CameraModel(K, np.zeros(5), 640, 480).to_dict()
    bad_k = tmp_path / "k.json"
    bad_k.write_text(json.dumps({**good, "K": [[1, 2, 3, 4]]}))
    with pytest.raises(CameraFileError, match=r"k\.json: .*K must be a 3x3 matrix, got 1x4") as e:
        load_camera(bad_k)
    assert e.value.path == bad_k
    # The model's own checks, named once with the file and the format it was read as.
    fx = tmp_path / "fx.json"
    fx.write_text(json.dumps({**good, "K": [[0, 0, 1], [0, 1, 1], [0, 0, 1]]}))
    with pytest.raises(CameraFileError, match=r"fx\.json: .*focal lengths must be positive") as e:
        load_camera(fx)
    assert str(e.value).count(str(fx)) == 1
    with pytest.raises(CameraFileError, match="no such file"):
        load_camera(tmp_path / "missing.yaml")
    with pytest.raises(CameraFileError, match="camera matrix K must be 3x3"):
        CameraModel(np.eye(2))


# --- scenes ---------------------------------------------------------------------------------
SCENE = {
    "robots": {"tb3": {"type": "turtlebot3_burger", "pose": [0, 0, 0], "controlled": True}},
    "cameras": {
        "front": {
            "robot": "tb3",
            "mount": {"x": 0.04, "z": 0.1},
            "intrinsics": {"width": 320, "height": 240, "hfov_deg": 60},
        }
    },
}


def _scene_file(tmp_path: Path, **front: object) -> Path:
    data = yaml.safe_load(yaml.safe_dump(SCENE))
    data["cameras"]["front"].update(front)
    p = tmp_path / "bad_scene.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize(
    ("front", "message"),
    [
        ({"fsp": 30}, "bad_scene.yaml: cameras.front.fsp: unknown key"),
        (
            {"effects": {"noise_sigma": -1}},
            "bad_scene.yaml: cameras.front.effects.noise_sigma: must not be negative, got -1",
        ),
        (
            {"effects": {"jpeg_quality": 500}},
            "bad_scene.yaml: cameras.front.effects.jpeg_quality: must be a whole number in 1..100",
        ),
        ({"intrinsics": {"width": 320, "height": 240, "K": [0, 1, 2, 3]}}, "focal lengths"),
    ],
)
def test_bad_scene_is_a_scene_error(tmp_path: Path, front: dict[str, object], message: str) -> None:
    with pytest.raises(SceneError) as e:
        load_scene(_scene_file(tmp_path, **front))
    assert str(e.value).startswith("bad_scene.yaml: ") and message in str(e.value)
    assert str(e.value).count("bad_scene.yaml") == 1  # named once, however deep it failed
    with pytest.raises(SceneError, match="unknown scene 'no_such_scene'"):
        load_scene("no_such_scene")


# --- detection and geometry -----------------------------------------------------------------
def test_detection_and_geometry_errors() -> None:
    with pytest.raises(DetectionError, match="unknown marker dictionary 'DICT_9X9_1'"):
        canonical_dictionary_name("DICT_9X9_1")
    nan = Detection(7, "DICT_5X5_250", np.full((4, 2), np.nan))
    with pytest.raises(GeometryError, match="marker 7 has NaN or inf corners"):
        estimate_pose(nan, CameraModel(K, np.zeros(5), 640, 480), 0.1)
    with pytest.raises(GeometryError, match="no proper rotation"):
        GroundPlane(np.diag([1.0, 1.0, -1.0, 1.0]))


# --- planning -------------------------------------------------------------------------------
W, H = 640, 480
CAMERA = CameraModel.from_fov(W, H, 80)
GROUND = GroundPlane.from_T_world_cam(downward_camera_pose(0.0, 0.0, 2.2, yaw=0.1))
MARKER_H = 0.192
ROBOT = (-1.0, -0.45, 0.6)
TARGET = (1.05, 0.5, -2.0)
# A wall across the arena, floor edge to floor edge: no path from the robot to the target.
WALL = (Box(0.0, 0.1, 0.3, 1.0), Box(0.0, 1.1, 0.3, 1.2), Box(0.0, -0.9, 0.3, 1.2))


def _plan(
    boxes: tuple[Box, ...] = WALL,
    robot: bool = True,
    target: tuple[float, float, float] | None = TARGET,
) -> PlanResult:
    markers = []
    if robot:
        markers.append(FlatMarker(0, ROBOT[0], ROBOT[1], ROBOT[2], 0.15, z=MARKER_H))
    if target is not None:
        markers.append(FlatMarker(1, *target, 0.15))
    image = render_overhead(OverheadScene(boxes=boxes, markers=markers, seed=1), CAMERA, GROUND)
    mapper = OverheadMapper(
        CAMERA,
        ground=GROUND,
        robot_marker_height=MARKER_H,
        robot_marker_offset=(0.0, 0.0),  # the synthetic robot's marker sits at its centre
        cell_m=0.05,
    )
    return mapper.plan(mapper.build(image))


def test_no_path_is_a_planning_error_with_no_path() -> None:
    plan = _plan()
    assert not plan.ok and plan.failure is PlanFailure.NO_PATH
    assert plan.to_dict()["failure"] == "no_path"
    with pytest.raises(PlanningError, match=r"^no path from robot to target: ") as e:
        plan.raise_if_failed()
    assert e.value.failure is PlanFailure.NO_PATH
    assert isinstance(e.value, MarkerServoError)


def test_other_plan_failures_and_a_good_plan() -> None:
    no_robot = _plan(robot=False)
    assert no_robot.failure is PlanFailure.ROBOT_NOT_SEEN
    assert no_robot.reason == "robot marker 0 not visible"
    no_target = _plan(target=None)
    assert no_target.failure is PlanFailure.TARGET_NOT_SEEN
    # 13 cm from a box (the robot needs radius + margin = 15.5 cm).
    blocked = _plan(boxes=(Box(0.55, -0.55, 0.35, 0.3),), target=(0.55 - 0.175 - 0.13, -0.55, 0))
    assert blocked.failure is PlanFailure.GOAL_BLOCKED
    assert blocked.reason.startswith("target inside an obstacle")
    ok = _plan(boxes=WALL[:1])
    assert ok.ok and ok.failure is None
    assert ok.raise_if_failed() is ok
    assert ok.to_dict()["failure"] is None
