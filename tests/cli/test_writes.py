"""Every command reads its inputs and writes only where it is told (issue 13: "no input
file is ever modified, and nothing is written outside --out").

The commands run as a user runs them (``python -m markerservo``, a process each) from an
empty working directory with an empty home; afterwards every input must be byte for byte
what it was, and the only new files anywhere under the test's folder, the home and the
system temp folder must be the ones the command was told to write.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from markerservo.camera_files import save_camera
from markerservo.report.video import VideoWriter
from markerservo.sim.scenes import SCENES_DIR
from tests.test_calibration import PLUMB_BOB, rendered_views

# Caches libraries keep in the home folder by design (fonts found once): not outputs.
CACHES = (".cache/matplotlib", ".config/matplotlib", ".cache/fontconfig")


def _tree(root: Path) -> dict[str, str]:
    """Relative path -> sha256 of every file under ``root``."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}  # fmt: skip


def _new_files(root: Path, since: float) -> set[str]:
    out = set()
    for p in root.rglob("*"):
        try:
            if p.is_file() and p.stat().st_mtime >= since:
                out.add(str(p))
        except OSError:  # another process's temp file, gone meanwhile
            continue
    return out


def _inputs(folder: Path) -> dict[str, Path]:
    """A user's inputs: calibration files in every writable format, photos of markers, a
    video, chessboard views, a scene file."""
    folder.mkdir()
    ren = folder / "render"
    subprocess.run([sys.executable, "-m", "markerservo", "sim", "render", "chase", "--ideal",
                    "--out", str(ren)], check=True, capture_output=True)  # fmt: skip
    photo = cv2.imread(str(ren / "front.png"))
    files = {"photo": ren / "front.png", "ost": ren / "front.yaml"}
    for fmt, name in (("opencv-yaml", "cam_cv.yaml"), ("json", "cam.json"), ("matlab", "cam.mat")):
        files[fmt] = folder / name
        save_camera(PLUMB_BOB, files[fmt], fmt)
    shutil.copy(SCENES_DIR / "chase.yaml", folder / "scene.yaml")
    files["scene"] = folder / "scene.yaml"
    with VideoWriter(folder / "walk.mp4", 10.0) as video:
        for k in range(5):
            video.write(np.roll(photo, 4 * k, axis=1))
    files["video"] = folder / "walk.mp4"
    views = folder / "views"
    views.mkdir()
    for name, img in rendered_views("plumb_bob", "chessboard", n=10):
        cv2.imwrite(str(views / name), img)
    files["views"] = views
    return files


def test_no_command_modifies_an_input_or_writes_outside_its_out(tmp_path: Path) -> None:
    files = _inputs(tmp_path / "in")
    before = _tree(tmp_path / "in")
    out, cwd, home = tmp_path / "out", tmp_path / "cwd", tmp_path / "home"
    for d in (out, cwd, home):
        d.mkdir()
    photos = [str(files["photo"])]
    commands = {
        "show": ["camera", "show", str(files["matlab"])],
        "convert": ["camera", "convert", str(files["ost"]), str(out / "cam.json")],
        "detect": ["detect", *photos, "--camera", str(files["ost"]), "--marker-size", "0.1",
                   "--json", str(out / "d.jsonl"), "--annotate", str(out / "ann")],
        "detect-video": ["detect", str(files["video"]), "--camera", str(files["ost"]),
                         "--marker-size", "0.1", "--json", str(out / "v.jsonl"),
                         "--annotate", str(out / "vann")],
        "calibrate": ["calibrate", str(files["views"]), "--corners", "8x6", "--square", "0.025",
                      "--out", str(out / "ost.yaml")],
        "render": ["sim", "render", str(files["scene"]), "--out", str(out / "render")],
        "sim": ["sim", "chase", "--scene", str(files["scene"]), "--duration", "1", "--out",
                str(out / "run")],
        "markers": ["markers", "generate", "--ids", "0-3", "--out", str(out / "m.pdf")],
    }  # fmt: skip
    env = {**os.environ, "HOME": str(home)}
    env.pop("MPLCONFIGDIR", None)
    since = time.time() - 1  # mtimes are coarse on some file systems
    for name, argv in commands.items():
        proc = subprocess.run([sys.executable, "-m", "markerservo", *argv], cwd=cwd, env=env,
                              capture_output=True, text=True, timeout=600)  # fmt: skip
        assert proc.returncode in (0, 3), (name, proc.stderr[-2000:])  # 3: no success in 1 s
    assert _tree(tmp_path / "in") == before  # not one byte of any input changed
    assert not list(cwd.iterdir())  # nothing in the working directory
    stray = {p for p in _new_files(home, since)
             if not any(str(home / c) in p for c in CACHES)}  # fmt: skip
    assert not stray
    # other processes on the machine write to the temp folder too: what a markerservo
    # process leaves there carries its name (the FastDDS profile, for one)
    temp = [p for p in Path(tempfile.gettempdir()).iterdir()
            if "markerservo" in p.name.lower() and p.stat().st_mtime >= since]  # fmt: skip
    assert not temp
    written = {str(Path(p).relative_to(out)).split("/")[0] for p in _new_files(out, since)}
    assert written == {"cam.json", "d.jsonl", "ann", "v.jsonl", "vann", "ost.yaml",
                       "coverage.png", "render", "run", "m.pdf"}  # fmt: skip
