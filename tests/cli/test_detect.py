"""``markerservo detect`` end to end on rendered images, folders and a video."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import warnings
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from markerservo.cli import main as cli_main
from tests.synthetic import Placed, pose_facing, render, test_camera

T3 = pose_facing(0.05, 0.02, 0.6, roll=0.3, pitch=0.2)
T5 = pose_facing(-0.1, 0.0, 0.9, yaw=0.4)


@pytest.fixture(scope="module")
def shots(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder: b.png (id 3), a.png (nothing), c.png (id 5, uint16), d.png (broken)."""
    d = tmp_path_factory.mktemp("shots")
    cv2.imwrite(str(d / "b.png"), render([Placed("DICT_5X5_250", 3, 0.1, T3)]))
    cv2.imwrite(str(d / "a.png"), render([]))
    img16 = render([Placed("DICT_5X5_250", 5, 0.1, T5)]).astype(np.uint16) * 257
    cv2.imwrite(str(d / "c.png"), cv2.cvtColor(img16, cv2.COLOR_GRAY2BGR))
    (d / "d.png").write_bytes(b"\x89PNG\r\n\x1a\n not really a png")
    (d / "notes.txt").write_text("not an image, not a source")
    return d


@pytest.fixture(scope="module")
def camera_json(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("cam") / "cam.json"
    p.write_text(json.dumps(test_camera().to_dict()))
    return p


def main(argv: list[str]) -> int:
    """The CLI entry point as a function: its exit code (typer exits through SystemExit)."""
    try:
        return cli_main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def read_jsonl(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_folder_sorted_by_name_broken_file_skipped(
    shots: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "det.jsonl"
    assert main(["detect", str(shots), "--json", str(out)]) == 1  # one input was skipped
    recs = read_jsonl(out)
    assert [Path(r["source"]).name for r in recs] == ["a.png", "b.png", "c.png"]
    assert [[d["id"] for d in r["detections"]] for r in recs] == [[], [3], [5]]
    assert all(r["frame"] == 0 for r in recs)
    det = recs[1]["detections"][0]
    assert set(det) >= {"id", "corners", "center"} and "tvec" not in det
    assert np.asarray(det["corners"]).shape == (4, 2)
    err = capsys.readouterr().err
    assert "d.png" in err and "skipped" in err  # reported, and the run went on
    assert "3 frame(s) read, 2 with markers" in err
    last = err.splitlines()[-1]
    assert last.startswith("error: 1 of 4 input(s) skipped") and "d.png" in last


def test_poses_with_camera_and_marker_size(shots: Path, camera_json: Path, tmp_path: Path) -> None:
    out = tmp_path / "det.jsonl"
    args = ["detect", str(shots / "b.png"), str(shots / "c.png"), "--json", str(out)]
    assert main([*args, "--camera", str(camera_json), "--marker-size", "0.1,5=0.1"]) == 0
    (b,), (c,) = (r["detections"] for r in read_jsonl(out))
    for det, T in ((b, T3), (c, T5)):
        assert {"tvec", "rvec", "distance_m", "bearing_deg", "reprojection_error_px"} <= set(det)
        assert np.allclose(det["tvec"], T[:3, 3], atol=0.01)
        assert det["distance_m"] == pytest.approx(np.linalg.norm(T[:3, 3]), abs=0.01)
        assert det["bearing_deg"] == pytest.approx(
            np.degrees(np.arctan2(-T[0, 3], T[2, 3])), abs=0.5
        )
    # --refine-edges: same markers, poses at least as close to the truth.
    assert main([*args, "-c", str(camera_json), "-s", "0.1", "--refine-edges"]) == 0
    (b_e,), (c_e,) = (r["detections"] for r in read_jsonl(out))
    for det, ref, T in ((b_e, b, T3), (c_e, c, T5)):
        err_e = np.linalg.norm(np.subtract(det["tvec"], T[:3, 3]))
        assert err_e <= np.linalg.norm(np.subtract(ref["tvec"], T[:3, 3])) + 1e-4
    # A per-id size is used: call marker 5 twice as big and its distance doubles.
    assert main([*args, "--camera", str(camera_json), "--marker-size", "0.1,5=0.2"]) == 0
    c2 = read_jsonl(out)[1]["detections"][0]
    assert c2["distance_m"] == pytest.approx(2 * c["distance_m"], rel=1e-3)


def test_json_to_stdout_is_only_json(shots: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["detect", str(shots / "b.png"), "--json", "-"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["detections"][0]["id"] == 3


def test_several_dictionaries_and_an_id_list(tmp_path: Path) -> None:
    img = render(
        [
            Placed("DICT_5X5_250", 74, 0.1, pose_facing(-0.15, 0.0, 0.7)),
            Placed("DICT_5X5_250", 9, 0.1, pose_facing(0.0, 0.1, 0.7)),
            Placed("DICT_APRILTAG_36h11", 22, 0.1, pose_facing(0.15, 0.0, 0.7)),
        ]
    )
    cv2.imwrite(str(tmp_path / "mix.png"), img)
    out = tmp_path / "o.jsonl"
    base = ["detect", str(tmp_path / "mix.png"), "--json", str(out)]
    assert main([*base, "--dict", "5X5_250", "--dict", "apriltag_36h11"]) == 0
    got = {(d["dictionary"], d["id"]) for d in read_jsonl(out)[0]["detections"]}
    assert got == {("DICT_5X5_250", 74), ("DICT_5X5_250", 9), ("DICT_APRILTAG_36h11", 22)}
    assert main([*base, "--ids", "0-9,22"]) == 0
    assert [d["id"] for d in read_jsonl(out)[0]["detections"]] == [9]


def test_annotated_images_keep_their_names(shots: Path, tmp_path: Path) -> None:
    ann = tmp_path / "ann"
    assert main(["detect", str(shots), "--annotate", str(ann)]) == 1  # d.png is broken
    assert sorted(p.name for p in ann.iterdir()) == ["a.png", "b.png", "c.png"]
    b = cv2.imread(str(ann / "b.png"))
    src = cv2.imread(str(shots / "b.png"))
    assert b.shape == src.shape and not np.array_equal(b, src)  # something was drawn


def _digests(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_outputs_never_replace_an_input(
    shots: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    photos = tmp_path / "photos"
    photos.mkdir()
    for p in shots.iterdir():
        (photos / p.name).write_bytes(p.read_bytes())
    before = _digests(photos)
    # annotated copies into the photos' own folder, --json onto a photo, --annotate onto one
    for args in (["--annotate", str(photos)], ["--json", str(photos / "c.png")],
                 ["--annotate", str(photos / "a.png")]):  # fmt: skip
        assert main(["detect", str(photos), *args]) == 1
        err = capsys.readouterr().err
        assert err.startswith("error:") and "input" in err and err.count("\n") == 1, err
    assert _digests(photos) == before  # not a byte changed, nothing added


def test_two_inputs_with_one_name_keep_both_annotations(shots: Path, tmp_path: Path) -> None:
    other = tmp_path / "other"
    other.mkdir()
    (other / "a.png").write_bytes((shots / "b.png").read_bytes())
    ann = tmp_path / "ann"
    assert main(["detect", str(shots / "a.png"), str(other / "a.png"), "--annotate", str(ann)]) == 0
    assert sorted(p.name for p in ann.iterdir()) == ["a.png", "a_2.png"]
    assert cv2.imread(str(ann / "a.png")).tobytes() != cv2.imread(str(ann / "a_2.png")).tobytes()


def test_video_in_annotated_video_out(tmp_path: Path) -> None:
    video = tmp_path / "clip.avi"
    vw = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (640, 480))
    assert vw.isOpened()
    for k in range(6):
        T = pose_facing(-0.1 + 0.04 * k, 0.0, 0.7)
        vw.write(cv2.cvtColor(render([Placed("DICT_5X5_250", 11, 0.1, T)]), cv2.COLOR_GRAY2BGR))
    vw.release()
    out, ann = tmp_path / "v.jsonl", tmp_path / "ann.mp4"
    assert main(["detect", str(video), "--json", str(out), "--annotate", str(ann)]) == 0
    recs = read_jsonl(out)
    assert [r["frame"] for r in recs] == list(range(6))
    assert all([d["id"] for d in r["detections"]] == [11] for r in recs)
    xs = [r["detections"][0]["center"][0] for r in recs]
    assert xs == sorted(xs)  # the marker moves right, frame by frame
    assert recs[1]["stamp"] == pytest.approx(0.1, abs=1e-3)
    if ann.exists():  # H.264 video through report.video
        cap = cv2.VideoCapture(str(ann))
        n = 0
        while cap.read()[0]:
            n += 1
        assert n == 6
    else:  # no video writer: annotated frames in a folder
        assert len(list(ann.with_suffix("").iterdir())) == 6
    assert main(["detect", str(video), "--json", str(out), "--max-frames", "2"]) == 0
    assert len(read_jsonl(out)) == 2


def test_user_errors_exit_1_with_one_line(
    shots: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["detect", str(tmp_path / "missing.png")]) == 1
    assert "missing.png" in capsys.readouterr().err
    assert main(["detect", str(shots / "d.png")]) == 1  # nothing at all could be read
    assert "no frame could be read" in capsys.readouterr().err
    assert main(["detect", str(shots / "b.png"), "--dict", "7X7_1"]) == 1
    assert "DICT_5X5_250" in capsys.readouterr().err  # lists the valid names
    assert main(["detect", str(shots / "b.png"), "--ids", "9-3"]) == 1
    assert main(["detect", str(shots / "b.png"), "--camera", str(tmp_path / "no.json")]) == 1
    assert "no.json" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["detect", str(shots / "b.png"), "--camera", str(bad), "-s", "0.1"]) == 1
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["detect", str(empty)]) == 1


def test_camera_of_another_resolution_is_refused(
    shots: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cam = tmp_path / "small.json"
    cam.write_text(json.dumps(test_camera(320, 240, 250).to_dict()))
    assert main(["detect", str(shots / "b.png"), "--camera", str(cam), "-s", "0.1"]) == 1
    assert "320x240" in capsys.readouterr().err


def test_a_video_without_a_video_extension_is_still_read(tmp_path: Path) -> None:
    avi = tmp_path / "clip.avi"
    vw = cv2.VideoWriter(str(avi), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (640, 480))
    assert vw.isOpened()
    for _ in range(3):
        vw.write(cv2.cvtColor(render([Placed("DICT_5X5_250", 4, 0.1, T3)]), cv2.COLOR_GRAY2BGR))
    vw.release()
    clip = avi.rename(tmp_path / "clip.bin")  # a video under a name that says nothing
    out = tmp_path / "o.jsonl"
    assert main(["detect", str(clip), "--json", str(out)]) == 0
    assert [[d["id"] for d in r["detections"]] for r in read_jsonl(out)] == [[4], [4], [4]]


def test_a_webcam_that_is_not_there(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["detect", "97"]) == 1  # an all-digit SOURCE is a webcam index
    err = capsys.readouterr().err
    assert "webcam 97" in err and "no frame could be read" in err


def test_backend_apriltag3_on_the_real_photos_finds_only_their_tags(
    real_data: Path, tmp_path: Path
) -> None:
    from markerservo.bench.detect import PRESENT

    out = tmp_path / "at3.jsonl"
    folder = real_data / "apriltag"
    args = ["detect", str(folder), "--dict", "tag36h11", "--json", str(out)]
    assert main([*args, "--backend", "apriltag3"]) == 0
    recs = {Path(r["source"]).name: r["detections"] for r in read_jsonl(out)}
    assert set(recs) >= set(PRESENT)
    found = 0
    for name, present in PRESENT.items():
        ids = [d["id"] for d in recs[name]]
        assert set(ids) <= present, f"{name}: ids {sorted(set(ids) - present)} are not there"
        assert len(ids) == len(set(ids))
        assert all(d["dictionary"] == "DICT_APRILTAG_36h11" for d in recs[name])
        found += len(ids)
    assert found >= 30  # of the 48 (AprilTag 3's defaults find 34; OpenCV 47-48)


def test_backend_errors_are_one_line(shots: Path, capsys: pytest.CaptureFixture[str]) -> None:
    img = str(shots / "b.png")
    assert main(["detect", img, "--backend", "apriltag3", "--dict", "5X5_250"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "DICT_5X5_250" in err and "opencv or auto" in err
    assert main(["detect", img, "--backend", "fast"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'fast'" in err and "auto, opencv, apriltag3" in err
    assert main(["detect", img, "--backend", "opencv", "--json", "-"]) == 0
    assert [d["id"] for d in json.loads(capsys.readouterr().out)["detections"]] == [3]


def test_backend_is_documented_in_help(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("COLUMNS", "160")  # rich wraps long metavars at 80 columns
    assert main(["detect", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "--backend" in out and "auto|opencv|apriltag3" in out


# --- issue 13: one bad input does not end the batch; library noise becomes our one line ---


def _stderr_lines(capsys: pytest.CaptureFixture[str]) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]


def test_a_bad_input_is_skipped_with_a_warning_and_the_batch_goes_on(
    shots: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.tiff"
    bad.write_bytes(b"II*\x00" + bytes(range(200)))  # a TIFF signature, then nonsense
    out = tmp_path / "d.jsonl"
    args = ["detect", str(shots / "b.png"), str(bad), str(shots / "c.png"), "--json", str(out)]
    assert main(args) == 1
    assert [[d["id"] for d in r["detections"]] for r in read_jsonl(out)] == [[3], [5]]
    lines = _stderr_lines(capsys)
    warnings = [ln for ln in lines if ln.startswith("warning:")]
    assert len(warnings) == 1 and warnings[0].startswith(f"warning: {bad}: ")
    assert lines[-1].startswith("error: 1 of 3 input(s) skipped") and "bad.tiff" in lines[-1]
    assert sum(ln.startswith("error:") for ln in lines) == 1


@pytest.mark.parametrize(
    ("ext", "dtype", "scale", "offset"),
    [(".tiff", np.float32, 1 / 255, 0.0), (".tiff", np.int16, 100.0, -12000.0),
     (".tiff", np.int16, 1.0, -1000.0), (".pfm", np.float32, 1e4, -3e5),
     (".hdr", np.float32, 1 / 255, 0.0), (".tiff", np.float64, 1.0, 0.5)],
)  # fmt: skip
def test_float_and_signed_images_are_detected(
    tmp_path: Path, ext: str, dtype: type, scale: float, offset: float
) -> None:
    gray = render([Placed("DICT_5X5_250", 7, 0.1, T3)]).astype(np.float64)
    img = (gray * scale + offset).astype(dtype)  # e.g. all negative, or far beyond 0..255
    if ext == ".hdr":  # Radiance files are colour only
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    path = tmp_path / f"deep{ext}"
    assert cv2.imwrite(str(path), img)
    out = tmp_path / "d.jsonl"
    assert main(["detect", str(path), "--json", str(out)]) == 0
    assert [d["id"] for d in read_jsonl(out)[0]["detections"]] == [7]


def test_nan_and_inf_pixels_are_detected_without_numpy_warnings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    img = render([Placed("DICT_5X5_250", 8, 0.1, T3)]).astype(np.float32) / 255
    img[:5] = np.nan
    img[-5:] = np.inf
    img[:, :5] = -np.inf
    path = tmp_path / "hdr_merge.tiff"
    assert cv2.imwrite(str(path), img)
    out = tmp_path / "d.jsonl"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a RuntimeWarning from numpy fails the test
        assert main(["detect", str(path), "--json", str(out)]) == 0
    assert [d["id"] for d in read_jsonl(out)[0]["detections"]] == [8]
    assert "warning" not in capsys.readouterr().err.lower()


def test_an_annotated_copy_that_cannot_be_written_is_a_warning(
    shots: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ann = tmp_path / "ann"
    (ann / "b.png").mkdir(parents=True)  # a folder where b.png's copy would go
    out = tmp_path / "d.jsonl"
    args = ["detect", str(shots / "b.png"), str(shots / "a.png"), "--annotate", str(ann)]
    assert main([*args, "--json", str(out)]) == 1
    assert len(read_jsonl(out)) == 2  # b.png's detections are reported all the same
    assert (ann / "a.png").is_file()  # and the next input was annotated
    lines = _stderr_lines(capsys)
    assert any(ln.startswith("warning:") and str(ann / "b.png") in ln for ln in lines)
    assert lines[-1].startswith("error: 1 of 2 input(s)")


def test_outputs_that_cannot_be_created_are_one_error_before_any_work(
    shots: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a_file = tmp_path / "notes.txt"
    a_file.write_text("x")
    for opt, target, words in (("--annotate", a_file, "is a file"),
                               ("--annotate", a_file / "a.mp4", "is a file"),
                               ("--json", a_file / "d.jsonl", "is a file"),
                               ("--json", tmp_path, "directory")):  # fmt: skip
        assert main(["detect", str(shots / "b.png"), opt, str(target)]) == 1
        (line,) = _stderr_lines(capsys)
        assert line.startswith(f"error: {opt} {target}") and words in line, line


def test_a_calibration_of_another_size_skips_only_those_frames(
    shots: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), cv2.resize(cv2.imread(str(shots / "b.png")), (320, 240)))
    cam = tmp_path / "cam.json"
    cam.write_text(json.dumps(test_camera().to_dict()))  # 640x480
    out = tmp_path / "d.jsonl"
    args = ["detect", str(small), str(shots / "b.png"), "-c", str(cam), "-s", "0.1"]
    assert main([*args, "--json", str(out)]) == 1
    (rec,) = read_jsonl(out)
    assert rec["source"].endswith("b.png") and "tvec" in rec["detections"][0]
    lines = _stderr_lines(capsys)
    (warning,) = [ln for ln in lines if ln.startswith("warning:")]
    assert "640x480" in warning and "320x240" in warning and "small.png" in warning
    assert lines[-1].startswith("error: 1 of 2 input(s)")


def _clip(path: Path, frames: int) -> None:
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (640, 480))
    assert vw.isOpened()
    for _ in range(frames):
        vw.write(cv2.cvtColor(render([Placed("DICT_5X5_250", 4, 0.1, T3)]), cv2.COLOR_GRAY2BGR))
    vw.release()


def test_a_video_that_stops_decoding_midway_is_a_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    clip = tmp_path / "clip.avi"
    _clip(clip, 10)
    data = clip.read_bytes()
    clip.write_bytes(data[: len(data) // 2])  # the header still says 10 frames
    out = tmp_path / "d.jsonl"
    assert main(["detect", str(clip), "--json", str(out)]) == 1
    n = len(read_jsonl(out))
    assert 0 < n < 10
    lines = _stderr_lines(capsys)
    assert any(f"after {n} of the 10 frames" in ln for ln in lines if ln.startswith("warning:"))
    assert lines[-1].startswith("error:")


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    """The command in a process of its own: what OpenCV/FFmpeg print to fd 2 shows."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("OPENCV_")}
    return subprocess.run([sys.executable, "-m", "markerservo", *args], capture_output=True,
                          text=True, timeout=120, env=env)  # fmt: skip


def test_a_missing_webcam_or_a_corrupt_video_is_exactly_one_line(tmp_path: Path) -> None:
    proc = _cli("detect", "97")
    assert proc.returncode == 1 and proc.stdout == ""
    assert proc.stderr.splitlines() == [
        "error: no frame could be read from webcam 97: there is no such camera, or another "
        "program is using it"
    ]
    clip = tmp_path / "clip.mp4"
    clip.write_bytes(b"\x00\x00\x00\x18ftypmp42" + bytes(4000))  # an mp4 with no moov atom
    proc = _cli("detect", str(clip))
    assert proc.returncode == 1
    (line,) = proc.stderr.splitlines()
    assert line.startswith(f"error: no frame could be read from {clip}: it cannot be opened")


def test_a_truncated_jpeg_is_read_as_far_as_it_goes_with_our_own_warning(tmp_path: Path) -> None:
    img = render([Placed("DICT_5X5_250", 6, 0.1, pose_facing(0.0, -0.05, 0.6))])
    _, buf = cv2.imencode(".jpg", img)
    jpg = tmp_path / "cut.jpg"
    jpg.write_bytes(buf.tobytes()[: int(len(buf) * 0.8)])  # the bottom rows are missing
    proc = _cli("detect", str(jpg), "--json", "-")
    assert proc.returncode == 0
    assert [d["id"] for d in json.loads(proc.stdout)["detections"]] == [6]
    warning, summary = proc.stderr.splitlines()
    assert (
        warning
        == f"warning: {jpg}: damaged image, read as far as it goes (the file ends early, truncated)"
    )
    assert summary.startswith("1 frame(s) read")


def test_a_decompression_bomb_is_refused_before_decoding(
    shots: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ihdr = b"IHDR" + struct.pack(">IIBBBBB", 60000, 60000, 8, 2, 0, 0, 0)
    idat = b"IDAT" + zlib.compress(bytes(1 << 20))
    png = b"\x89PNG\r\n\x1a\n" + b"".join(
        struct.pack(">I", len(c) - 4) + c + struct.pack(">I", zlib.crc32(c)) for c in (ihdr, idat)
    )
    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(png)
    assert main(["detect", str(shots / "b.png"), str(bomb)]) == 1
    lines = _stderr_lines(capsys)
    (warning,) = [ln for ln in lines if ln.startswith("warning:")]
    assert "60000x60000" in warning and "scale it down" in warning


def test_a_calibration_without_image_size_is_used_with_one_warning(
    shots: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A file that recorded no image size takes the frames' size, and says so once (not
    once per frame); its poses are those of the same calibration with the size."""
    sized = test_camera().to_dict()
    cam = tmp_path / "nosize.json"
    cam.write_text(json.dumps({**sized, "width": None, "height": None}))
    capsys.readouterr()
    b = str(shots / "b.png")
    code = main(["detect", b, b, "--camera", str(cam), "--marker-size", "0.1",
                 "--json", str(tmp_path / "no.jsonl")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 0
    warned = [ln for ln in err.splitlines() if ln.startswith("warning:")]
    assert len(warned) == 1 and "has no image size" in warned[0], err
    main(["detect", b, "--marker-size", "0.1", "--json", str(tmp_path / "s.jsonl"),
          "--camera", _write(tmp_path / "sized.json", sized)])  # fmt: skip
    with_size = read_jsonl(tmp_path / "s.jsonl")[0]["detections"][0]["tvec"]
    without = [r["detections"][0]["tvec"] for r in read_jsonl(tmp_path / "no.jsonl")]
    assert without == [with_size, with_size]


def _write(path: Path, doc: dict) -> str:
    path.write_text(json.dumps(doc))
    return str(path)


def test_ctrl_c_mid_video_keeps_every_line_written_and_exits_130(tmp_path: Path) -> None:
    import signal
    import time

    from markerservo.report.video import VideoWriter

    frame = cv2.cvtColor(render([Placed("DICT_5X5_250", 3, 0.1, T3)]), cv2.COLOR_GRAY2BGR)
    video = tmp_path / "long.mp4"
    with VideoWriter(video, 30.0) as w:
        for k in range(600):
            w.write(np.roll(frame, k % 40, axis=1))
    out = tmp_path / "d.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "markerservo", "detect", str(video),
                             "--json", str(out)], stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and len(out.read_text().splitlines()) >= 5:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the video ended before the signal"
        proc.send_signal(signal.SIGINT)
        stderr = proc.communicate(timeout=60)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and "Traceback" not in stderr, stderr
    lines = read_jsonl(out)  # every line whole
    assert 5 <= len(lines) < 600 and [r["frame"] for r in lines] == list(range(len(lines)))
