"""``markerservo plan`` end to end on rendered overhead images."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import pytest

from markerservo.camera import CameraModel
from markerservo.cli import main as cli_main
from markerservo.planning import GroundPlane
from markerservo.planning.synthetic import (
    Box,
    Disc,
    FlatMarker,
    OverheadScene,
    downward_camera_pose,
    render_overhead,
)

CAM = CameraModel.from_fov(800, 600, 80)
T_WORLD_CAM = downward_camera_pose(0.0, 0.0, 2.2)


def main(argv: list[str]) -> int:
    try:
        return cli_main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def _scene(wall: bool) -> OverheadScene:
    boxes = [Box(0.0, 0.0, 0.3, 1.0)]
    if wall:
        boxes += [Box(0.0, 1.0, 0.3, 1.2), Box(0.0, -1.0, 0.3, 1.2)]
    return OverheadScene(
        boxes=boxes,
        markers=[FlatMarker(0, -1.0, -0.3, 0.0, z=0.192), FlatMarker(1, 1.0, 0.4, math.pi / 2)],
        discs=[Disc(-1.0, -0.3, height=0.192)],
    )


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("plan")
    ground = GroundPlane.from_T_world_cam(T_WORLD_CAM)
    for name, wall in (("open", False), ("wall", True)):
        cv2.imwrite(str(d / f"{name}.png"), render_overhead(_scene(wall), CAM, ground))
    plain = d / "cam.json"
    plain.write_text(json.dumps(CAM.to_dict()))
    with_ext = d / "cam_ext.json"
    with_ext.write_text(json.dumps({**CAM.to_dict(), "T_world_cam": T_WORLD_CAM.tolist()}))
    return {
        "dir": d,
        "open": d / "open.png",
        "wall": d / "wall.png",
        "plain": plain,
        "ext": with_ext,
    }


@pytest.mark.parametrize("cell", ["40px", "0.05"])
def test_plan_writes_map_and_waypoints(files: dict[str, Path], tmp_path: Path, cell: str) -> None:
    out = tmp_path / "out"
    argv = ["plan", str(files["open"]), "--camera", str(files["ext"]), "--cell", cell]
    argv += ["--bounds", "-1.5,-1,1.5,1", "--robot-marker-offset", "-0.032,0"]
    assert main([*argv, "--out", str(out)]) == 0
    doc = json.loads((out / "waypoints.json").read_text())
    assert doc["ok"] and doc["reason"] == "" and doc["ground"] == "extrinsics"
    assert doc["waypoints"][-1]["m"] == pytest.approx([1.0, 0.4], abs=0.01)
    assert all(len(w["px"]) == 2 and len(w["m"]) == 2 for w in doc["waypoints"])
    assert doc["robot"]["x"] == pytest.approx(-1.0 + 0.032, abs=0.01)  # base ahead of marker
    assert doc["length_m"] > 2.0
    img = cv2.imread(str(out / "map.png"))
    assert img is not None and img.shape == (600, 800, 3)


def test_plan_without_extrinsics_uses_the_floor_marker(
    files: dict[str, Path], tmp_path: Path
) -> None:
    out = tmp_path / "out"
    assert (
        main(
            [
                "plan",
                str(files["open"]),
                "--camera",
                str(files["plain"]),
                "--cell",
                "0.05",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    doc = json.loads((out / "waypoints.json").read_text())
    assert doc["ground"] == "floor markers"
    # The floor frame is the target's own: it sits at the origin.
    assert doc["waypoints"][-1]["m"] == pytest.approx([0.0, 0.0], abs=0.01)


def test_no_path_exits_3_with_the_reason(
    files: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    code = main(
        [
            "plan",
            str(files["wall"]),
            "--camera",
            str(files["ext"]),
            "--cell",
            "0.05",
            "--out",
            str(out),
        ]
    )
    assert code == 3  # ran, no plan: not a usage error
    assert "no path from robot to target" in capsys.readouterr().out
    doc = json.loads((out / "waypoints.json").read_text())
    assert not doc["ok"] and doc["reason"].startswith("no path") and doc["waypoints"] == []
    assert (out / "map.png").is_file()


def test_bad_inputs_are_one_line_errors(
    files: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["plan", str(tmp_path / "none.png"), "--camera", str(files["ext"])]) == 1
    assert "cannot read image" in capsys.readouterr().err
    assert main(["plan", str(files["open"]), "--camera", str(files["ext"]), "--cell", "big"]) == 1
    assert "cell size" in capsys.readouterr().err
    assert main(["plan", str(files["open"]), "--camera", str(files["ext"]), "--bounds", "1,2"]) == 1
    assert "bounds" in capsys.readouterr().err
    other = CameraModel.from_fov(640, 480, 80)
    cam = tmp_path / "small.json"
    cam.write_text(json.dumps(other.to_dict()))
    assert main(["plan", str(files["open"]), "--camera", str(cam)]) == 1
    assert "640x480" in capsys.readouterr().err
