"""``markerservo sweep`` as a user runs it (a subprocess each): bad input is one line and
exit 1, a sweep writes its table, summary and plots, and Ctrl-C mid-sweep stops the
workers and leaves the finished rows (exit 130)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from markerservo.batch.table import read_csv

ROOT = Path(__file__).resolve().parents[2]
MARKERSERVO = Path(sys.executable).with_name("markerservo")


def _sweep(*args: str) -> list[str]:
    return [str(MARKERSERVO), "sweep", *args]


def _run(args: list[str], env: dict[str, str] | None = None,
         timeout: float = 120) -> subprocess.CompletedProcess[str]:  # fmt: skip
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          env=env)  # fmt: skip


@pytest.mark.parametrize(
    ("args", "words"),
    [(["chasee"], "unknown behaviour 'chasee'"),
     (["chase", "-p", "k_lin=fast"], "--param k_lin=fast: 'fast' is no float value"),
     (["chase", "-p", "k_lni=1"], "did you mean k_lin?"),
     (["chase", "-p", "k_lin=0.2:1"], "add --sample N"),
     (["chase", "-p", "resume_distance=0.03"], "resume thresholds"),
     (["chase", "--seeds", "5:2"], "--seeds 5:2: 5:2 is empty"),
     (["chase", "--seeds", "x"], "is not a seed"),
     (["chase", "--scene", "no_such_scene"], "no_such_scene"),
     (["chase", "--duration", "nan"], "--duration nan"),
     (["chase", "--backend", "dask"], "--backend dask: choose local or ray"),
     (["chase", "--address", "127.0.0.1:1"], "--address is for --backend ray"),
     (["chase", "--backend", "ray", "--address", "127.0.0.1:1"], "no Ray cluster answers there"),
     (["chase", "--backend", "ray", "--address", "nowhere"], "give HOST:PORT")],
)  # fmt: skip
def test_bad_input_is_one_error_line_and_exit_1(
    args: list[str], words: str, tmp_path: Path
) -> None:
    r = _run(_sweep(*args, "--out", str(tmp_path / "out")))
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 1, r.stderr
    assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "out").exists()


def test_ray_missing_is_one_line_saying_how_to_install_it(tmp_path: Path) -> None:
    fake = tmp_path / "site" / "ray"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('No module named ray')\n")
    env = {**os.environ, "PYTHONPATH": str(fake.parent)}
    r = _run(_sweep("chase", "--backend", "ray", "--out", str(tmp_path / "out")), env=env)
    assert r.returncode == 1
    assert r.stderr.strip().splitlines() == [
        "error: --backend ray needs Ray, which is not installed: pip install "
        "'markerservo[ray]' (or pip install 'ray>=2.9'), or use --backend local"
    ]


def test_a_sweep_writes_the_table_summary_and_plots(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    r = _run(_sweep("chase", "--seeds", "0:2", "-p", "k_lin=0.5,1.0", "--duration", "4",
                    "--ideal", "--jobs", "2", "--out", str(out)))  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "sweep: 4 runs of chase" in r.stderr and "[4/4]" in r.stderr
    rows = read_csv(out / "runs.csv")
    assert [(row["index"], row["seed"], row["param_k_lin_per_s"]) for row in rows] == [
        ("0", "0", "0.5"),
        ("1", "1", "0.5"),
        ("2", "0", "1.0"),
        ("3", "1", "1.0"),
    ]
    assert {"success", "reason", "true_final_distance_error_m", "true_final_heading_error_deg",
            "sim_time_s", "wall_time_s"} <= set(rows[0])  # fmt: skip
    assert all(row["profile"] == "ideal" and row["sim_time_s"] for row in rows)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is True and summary["runs"] == 4
    assert summary["successes"] == sum(row["success"] == "1" for row in rows)
    assert [g["runs"] for g in summary["by_param"]["k_lin"]] == [2, 2]
    assert json.loads((out / "runs.json").read_text())["spec"]["params"]["k_lin"] == [0.5, 1.0]
    for name in ("success_vs_k_lin.png", "error_vs_k_lin.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "k_lin" in r.stdout and "all" in r.stdout  # the summary table


def test_figures_write_each_runs_directory(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    r = _run(_sweep("chase", "--seeds", "3", "--duration", "1", "--ideal", "--figures",
                    "--out", str(out)))  # fmt: skip
    assert r.returncode == 0, r.stderr
    metrics = json.loads((out / "runs" / "0000" / "metrics.json").read_text())
    row = read_csv(out / "runs.csv")[0]
    assert row["run_dir"] == str((out / "runs" / "0000").resolve())
    assert metrics["success"] == (row["success"] == "1")
    assert (out / "runs" / "0000" / "errors.png").is_file()


def _children(pid: int) -> set[int]:
    """The processes whose parent is ``pid`` (its workers), from /proc."""
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rpartition(")")[2].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_ctrl_c_keeps_the_finished_runs_and_exits_130(jobs: str, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    proc = subprocess.Popen(
        _sweep("chase", "--seeds", "0:12", "--duration", "6", "--ideal", "--jobs", jobs,
               "--out", str(out)),
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert proc.stderr is not None
    seen = []
    for line in proc.stderr:  # wait for the first finished run, then interrupt
        seen.append(line)
        if re.match(r"\[\s*1/12\]", line):
            break
    workers = _children(proc.pid)
    assert len(workers) == (2 if jobs == "2" else 0)
    proc.send_signal(signal.SIGINT)
    # the rest through the same reader: the lines it read ahead with the first one (a run
    # finished just after it) are in its buffer, which communicate() would skip
    rest_err = proc.stderr.read()
    assert proc.stdout is not None
    proc.stdout.read()
    proc.wait(timeout=60)
    stderr = "".join(seen) + rest_err
    assert proc.returncode == 130, stderr
    finished = len(re.findall(r"^\[\s*\d+/12\]", stderr, re.M))
    rows = read_csv(out / "runs.csv")
    assert 1 <= len(rows) == finished < 12, stderr
    assert [int(r["index"]) for r in rows] == sorted(int(r["index"]) for r in rows)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["planned"] == 12
    assert summary["runs"] == len(rows)
    assert f"interrupted after {finished} of 12 runs" in stderr and "Traceback" not in stderr
    assert not any(Path(f"/proc/{w}").exists() for w in workers)  # no worker left running
