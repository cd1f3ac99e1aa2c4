"""Ctrl-C on a real ``markerservo sim chase`` process: the robot is stopped and the run
directory is complete (issue 4: "Ctrl-C stops the robot and still writes a complete run
directory")."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

FILES = {
    "video.mp4",
    "errors.png",
    "commands.png",
    "trajectory.png",
    "metrics.json",
    "events.jsonl",
}


def test_sigint_mid_run_leaves_a_complete_run_directory(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "markerservo",
            "sim",
            "chase",
            "--out",
            str(out),
            "--duration",
            "60",
            # hold the goal until the time runs out: the run is still going when SIGINT comes
            "--full-duration",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # started as a background job of a script is: with SIGINT ignored (inherited)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    try:
        events = out / "events.jsonl"
        deadline = time.monotonic() + 120
        # wait until the loop is running: a few state/sample lines are on disk
        while time.monotonic() < deadline and proc.poll() is None:
            if events.exists() and len(events.read_text().splitlines()) >= 2:
                break
            time.sleep(0.2)
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        proc.send_signal(signal.SIGINT)
        _stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 3, stderr[-2000:]
    assert "Traceback" not in stderr
    assert {p.name for p in out.iterdir()} >= FILES
    m = json.loads((out / "metrics.json").read_text())
    assert m["interrupted"] is True and m["success"] is False
    assert m["reason"].startswith("interrupted by user at ")
    last = json.loads((out / "events.jsonl").read_text().splitlines()[-1])
    assert last["kind"] == "end" and last["interrupted"] is True
