"""``markerservo camera show/convert`` through the real CLI entry point."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from markerservo.camera import CameraModel
from markerservo.camera_files import load_camera
from markerservo.cli import main

K = np.array([[612.5, 0.0, 321.25], [0.0, 610.75, 239.5], [0.0, 0.0, 1.0]])
DIST = np.array([0.12, -0.25, 1e-3, -2e-4, 0.03])


def run(argv: list[str]) -> int:
    """main() returns 1 on a user error; typer ends a successful command with SystemExit."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


@pytest.fixture
def ros_file(tmp_path: Path) -> Path:
    path = tmp_path / "ost.yaml"
    CameraModel(K, DIST, 640, 480, name="front").save(path)
    return path


def test_show_json_is_exactly_to_dict(ros_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["camera", "show", str(ros_file), "--json"]) == 0
    out = capsys.readouterr().out
    assert json.loads(out) == CameraModel(K, DIST, 640, 480, name="front").to_dict()
    assert out.count("\n") == 1  # one JSON object on one line, nothing else


def test_show_json_without_size_gives_nulls(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "c.yml"
    CameraModel(K, DIST).save(path)
    assert run(["camera", "show", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["width"] is None and doc["height"] is None
    assert doc["K"] == K.tolist()


def test_show_table(ros_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(["camera", "show", str(ros_file)]) == 0
    out = capsys.readouterr().out
    for text in ("ROS camera_info YAML", "front", "plumb_bob", "640x480", "612.5", "321.25"):
        assert text in out
    # hfov = 2 atan(640 / (2 * 612.5)) = 55.17 deg
    assert "hfov" in out and "55.17 deg" in out and "vfov" in out


def test_show_table_real_matlab_without_size(
    real_data: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = real_data / "matlab" / "cameraParams_IntrinsicMatrix_style.mat"
    assert run(["camera", "show", str(path)]) == 0
    out = capsys.readouterr().out
    assert "MATLAB" in out and "not stored" in out and "hfov" not in out
    assert "658.698" in out  # cx after the 1-based -> 0-based shift (MATLAB 659.6976)
    assert "-1.62478" in out  # skew kept


def test_show_escapes_names(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "c.yml"
    CameraModel(K, DIST, name="[bold]cam").save(path)
    assert run(["camera", "show", str(path)]) == 0
    assert "[bold]cam" in capsys.readouterr().out


def test_convert_prints_one_line_and_round_trips(
    ros_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for ext in (".xml", ".yml", ".json", ".mat"):
        out_path = tmp_path / f"out{ext}"
        assert run(["camera", "convert", str(ros_file), str(out_path)]) == 0
        out = capsys.readouterr().out
        assert out.count("\n") == 1 and out.startswith(f"wrote {out_path}")
        back = load_camera(out_path)
        np.testing.assert_array_equal(back.K, K)
        np.testing.assert_array_equal(back.dist, DIST)
        assert back.size == (640, 480)


def test_convert_real_matlab_to_ros(
    real_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_path = tmp_path / "from_matlab.yaml"
    src = real_data / "matlab" / "cameraParams_K_style.mat"
    assert run(["camera", "convert", str(src), str(out_path)]) == 0
    assert "ROS camera_info YAML" in capsys.readouterr().out
    cam = load_camera(out_path)
    assert cam.cx == pytest.approx(326.27888401, rel=1e-9)
    assert cam.size == (640, 480)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["camera", "show", "{tmp}/missing.yaml"], "no such file"),
        (["camera", "convert", "{ros}", "{tmp}/out.txt"], "cannot tell the format"),
        (["camera", "convert", "{ros}", "{ros}"], "same file"),
        (["camera", "show", "{tmp}/bad.json"], "is not valid JSON"),
        # brackets in a message are text, not rich markup
        (["camera", "show", "{tmp}/size.yml"], "image_size must be [width, height]"),
    ],
)
def test_user_errors_are_one_line(
    argv: list[str],
    message: str,
    ros_file: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    (tmp_path / "bad.json").write_text('{"K": [[1, 0')
    (tmp_path / "size.yml").write_text(
        "%YAML:1.0\nK: [300, 0, 320, 0, 300, 240, 0, 0, 1]\nimage_size: [640, 480, 3]\n"
    )
    args = [a.format(tmp=tmp_path, ros=ros_file) for a in argv]
    assert run(args) == 1
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert err.strip().count("\n") == 0 and err.startswith("error:")


@pytest.mark.parametrize("launcher", ["python -m", "console script"])
def test_real_subprocess(ros_file: Path, tmp_path: Path, launcher: str) -> None:
    root = Path(__file__).resolve().parents[2]
    if launcher == "python -m":
        prefix = [sys.executable, "-m", "markerservo"]
    else:
        script = Path(sys.executable).parent / "markerservo"
        if not script.exists():
            pytest.skip(f"{script} is not installed (pip install -e . creates it)")
        prefix = [str(script)]
    cmd = [*prefix, "camera", "show", str(ros_file), "--json"]
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=root, timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == load_camera(ros_file).to_dict()
    bad = tmp_path / "empty.yaml"
    bad.write_text("")
    cmd[-2] = str(bad)
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=root, timeout=60, check=False)
    assert done.returncode == 1
    assert "empty.yaml: is empty" in done.stderr and "Traceback" not in done.stderr


def test_show_does_not_send_escape_sequences_to_the_terminal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A camera_name that sets the window title, clears the screen and rings the bell is
    printed as escapes, in the table and in the one-line error."""
    evil = "cam\x1b]0;pwned\x07\x1b[2J\r\x9b31m\u202eok"
    path = tmp_path / "c.yaml"
    CameraModel(K, DIST, 640, 480, name=evil).save(path)
    assert run(["camera", "show", str(path)]) == 0
    out = capsys.readouterr().out
    for c in "\x1b\x07\r\x9b\u202e":
        assert c not in out
    assert "cam\\x1b]0;pwned\\x07\\x1b[2J\\r\\x9b31m\\u202eok" in out
    # the error line too (here naming a file whose name holds the sequence)
    assert run(["camera", "show", str(tmp_path / f"{evil}.yaml")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error:") and "no such file" in err and err.count("\n") == 1
    for c in "\x1b\x07\r\x9b\u202e":
        assert c not in err


# --- issue 13: a calibration without an image size, a principal point outside it -------


@pytest.fixture
def no_size(tmp_path: Path) -> Path:
    path = tmp_path / "old.json"  # like an IntrinsicMatrix-style MATLAB file: no ImageSize
    CameraModel(K, DIST).save(path)
    return path


def test_show_warns_that_the_file_has_no_image_size(
    no_size: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for extra in ([], ["--json"]):
        assert run(["camera", "show", str(no_size), *extra]) == 0
        captured = capsys.readouterr()
        assert captured.err.startswith(f"warning: {no_size} stores no image size")
        assert captured.err.count("\n") == 1
    assert json.loads(captured.out)["width"] is None  # stdout stays the JSON alone


def test_convert_to_ros_needs_a_size_and_writes_no_zero(
    no_size: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "ost.yaml"
    assert run(["camera", "convert", str(no_size), str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error:") and "--size WIDTHxHEIGHT" in err and err.count("\n") == 1
    assert not out.exists()
    assert run(["camera", "convert", str(no_size), str(out), "--size", "640x480"]) == 0
    assert "image_width: 640\n" in out.read_text() and load_camera(out).size == (640, 480)


def test_convert_to_a_format_that_can_omit_the_size_says_so(
    no_size: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "c.yml"
    assert run(["camera", "convert", str(no_size), str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.err.startswith("warning:") and f"{out} is written without one" in captured.err
    assert load_camera(out).width is None and "image_width" not in out.read_text()


@pytest.mark.parametrize(
    ("size", "message"),
    [
        ("640", "give WIDTHxHEIGHT"),
        ("0x480", "give WIDTHxHEIGHT"),
        ("100x80", r"--size 100x80: principal point (321.25, 239.5) lies outside the 100x80 image"),
    ],
)
def test_convert_size_errors(
    no_size: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], size: str, message: str
) -> None:
    assert run(["camera", "convert", str(no_size), str(tmp_path / "o.yaml"), "--size", size]) == 1
    err = capsys.readouterr().err
    assert message in err and err.startswith("error:") and err.count("\n") == 1


def test_convert_size_must_agree_with_the_files(
    ros_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        run(["camera", "convert", str(ros_file), str(tmp_path / "o.json"), "--size", "1280x960"])
        == 1
    )
    assert "calibrated at 640x480, not 1280x960" in capsys.readouterr().err
    assert (
        run(["camera", "convert", str(ros_file), str(tmp_path / "o.json"), "--size", "640x480"])
        == 0
    )


def test_a_principal_point_outside_the_image_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "pp.json"
    bad = CameraModel(K, DIST, 640, 480).to_dict()
    bad["K"][0][2] = 700.0  # cx beyond the right edge
    path.write_text(json.dumps(bad))
    assert run(["camera", "show", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}: principal point (700, 239.5) lies outside the 640x480")
    assert err.count("\n") == 1


def test_an_over_long_path_is_one_short_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / ("x" * 5000 + ".yaml")
    assert run(["camera", "show", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error:") and "path is too long" in err
    assert err.count("\n") == 1 and len(err) < 400
    assert run(["camera", "convert", str(path), str(tmp_path / "o.json")]) == 1
    assert "path is too long" in capsys.readouterr().err
