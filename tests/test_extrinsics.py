"""A fixed camera's pose from a file (markerservo.extrinsics): what ``sim render`` writes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from markerservo.cli import main
from markerservo.errors import CameraFileError
from markerservo.extrinsics import load_extrinsics, read_extrinsics
from markerservo.pose import inv, rot_x, se3
from markerservo.sim.world import World


def test_sim_render_extrinsics_load_as_the_worlds_camera_pose(tmp_path: Path) -> None:
    assert main(["sim", "render", "overhead_arena", "--out", str(tmp_path)]) == 0
    T = load_extrinsics(tmp_path / "overhead_extrinsics.yaml")
    truth = World.from_scene("overhead_arena").cameras["overhead"].T_world_cam
    assert truth is not None and np.allclose(T, truth, atol=1e-8)


def test_t_cam_floor_is_inverted_and_opencv_matrices_are_read(tmp_path: Path) -> None:
    T = se3(rot_x(2.5), [0.1, -0.2, 1.8])
    p = tmp_path / "ext.yaml"
    p.write_text(yaml.safe_dump(
        {"extrinsics": {"T_cam_floor": {"rows": 4, "cols": 4, "data": inv(T).ravel().tolist()}}}
    ))  # fmt: skip
    assert np.allclose(load_extrinsics(p), T)
    assert read_extrinsics(p) is not None


@pytest.mark.parametrize(
    "text,match",
    [
        ("image_width: 640\n", "holds no T_world_cam"),
        ("T_world_cam: [1, 2, 3]\n", "4x4 matrix"),
        ("T_world_cam: " + str(np.diag([2.0, 1, 1, 1]).tolist()) + "\n", "not a rigid transform"),
        ("T_world_cam: " + str(np.diag([1.0, 1, -1, 1]).tolist()) + "\n", "not a rigid transform"),
    ],
)
def test_bad_files_say_what_they_should_hold(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "ext.yaml"
    p.write_text(text)
    with pytest.raises(CameraFileError, match=match):
        load_extrinsics(p)


def test_a_missing_file_is_named() -> None:
    with pytest.raises(CameraFileError, match=r"nowhere\.yaml not found"):
        load_extrinsics("nowhere.yaml")


def test_yaml_aliases_are_refused_not_expanded(tmp_path: Path) -> None:
    """A "billion laughs" file: 9 levels of 9 aliases (9^9 rows if expanded)."""
    lines = ["a0: &a0 [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 10)]
    p = tmp_path / "bomb.yaml"
    p.write_text("\n".join(lines) + "\nT_world_cam: *a9\n")
    with pytest.raises(CameraFileError, match=r"bomb\.yaml: YAML aliases .* not allowed"):
        load_extrinsics(p)
    with pytest.raises(CameraFileError, match="aliases"):
        read_extrinsics(p)  # also when asked only whether the file has extrinsics


@pytest.mark.parametrize(
    ("text", "match"),
    [
        # libyaml stops at 1000 levels (not YAML then), Python's parser at the recursion limit
        (
            "T_world_cam: " + "[" * 5000 + "]" * 5000 + "\n",
            "nested too deeply|holds no T_world_cam",
        ),
        ("T_world_cam: " + "[" * 990 + "]" * 990 + "\n", "nested too deeply|4x4 matrix"),
        ("T_world_cam: [" + ", ".join(["1" + "0" * 400] * 16) + "]\n", "4x4 matrix"),
    ],
)
def test_hostile_yaml_is_a_one_line_error(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "ext.yaml"
    p.write_text(text)
    with pytest.raises(CameraFileError, match=match) as exc:
        load_extrinsics(p)
    assert "\n" not in str(exc.value)


def test_a_huge_file_is_refused_unread_but_is_no_error_beside_a_calibration(tmp_path: Path) -> None:
    p = tmp_path / "big.yaml"
    with p.open("wb") as f:
        f.truncate(5 * 1024 * 1024)  # sparse: no disk used
    with pytest.raises(CameraFileError, match=r"big\.yaml: is 5242880 bytes, too large"):
        load_extrinsics(p)
    assert read_extrinsics(p) is None  # e.g. plan asking a large .mat calibration for a pose
