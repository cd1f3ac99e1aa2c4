"""Batches of simulated runs: N chase runs as N separate ``markerservo sim`` commands, as
one ``markerservo sweep --jobs 1`` (one process reusing its imports, no per-run figures)
and as ``--jobs 2`` (two worker processes); optionally ``--backend ray`` on a local Ray
instance. Each is the command a user types, timed from outside (wall clock and the CPU
time of the child processes), measured one after the other in one run of this script,
with the machine and its load average before and after each.

It also checks that all of them ran the same runs: the sweeps' tables are equal without
their wall-clock columns, and each separate run's ``metrics.json`` has the success and
true final errors of its row (in a working tree that others edit meanwhile, a change of
the simulator between the phases shows here).

OpenCV: a sweep's workers (and its single process with --jobs 1) run OpenCV on one thread
(``cv2.setNumThreads(1)``, ``markerservo.batch.backends``); the separate ``sim`` runs use
OpenCV's default, as a user's would.

    .venv/bin/python benchmarks/bench_sweep.py [--runs 200] [--duration 60] [--ray] [--ideal]
        [--out DIR] [--json results.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
MARKERSERVO = str(Path(sys.executable).with_name("markerservo"))  # --markerservo: another


def machine() -> dict[str, Any]:
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import cv2

    return {"platform": platform.platform(), "python": platform.python_version(),
            "cpu_count": os.cpu_count(), "cpu": model, "opencv": cv2.__version__,
            "opencv_default_threads": cv2.getNumThreads()}  # fmt: skip


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def timed(label: str, commands: list[list[str]]) -> dict[str, Any]:
    """Run the commands one after the other; wall time and the children's CPU time."""
    before, la0 = resource.getrusage(resource.RUSAGE_CHILDREN), load()
    t0 = time.perf_counter()
    for cmd in commands:
        r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        if r.returncode not in (0, 3):  # 3: a sim run that did not reach its goal
            sys.exit(f"{label}: {' '.join(cmd)} failed ({r.returncode}):\n{r.stderr[-2000:]}")
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    out = {"label": label, "wall_s": wall, "cpu_s": cpu, "load_before": la0,
           "load_after": load()}  # fmt: skip
    print(f"  {label}: {wall:.1f} s wall, {cpu:.1f} s CPU, load average "
          f"{la0} -> {out['load_after']}", flush=True)  # fmt: skip
    return out


def rows(path: Path) -> list[dict[str, str]]:
    from markerservo.batch.table import read_csv

    return [{k: v for k, v in r.items() if not k.startswith("wall_")} for r in read_csv(path)]


def same_runs(cli_dirs: list[Path], table: list[dict[str, str]]) -> int:
    """How many separate runs' metrics.json have the success and true final errors of
    their row (sim_time_s is left out: the recorder's is the last sample's, a step
    before the runner's end)."""
    same = 0
    for d, row in zip(cli_dirs, table, strict=True):
        m = json.loads((d / "metrics.json").read_text())
        ok = bool(m["success"]) == (row["success"] == "1")
        for k in ("true_final_distance_error_m", "true_final_heading_error_deg"):
            v, cell = m.get(k), row.get(k, "")
            if isinstance(v, float) and math.isfinite(v):
                ok = ok and bool(cell) and float(cell) == v
        same += ok
    return same


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--ray", action="store_true", help="also --backend ray (local instance)")
    ap.add_argument("--ideal", action="store_true", help="ideal sensing (default: realistic)")
    ap.add_argument("--out", type=Path, default=None, help="keep the outputs here")
    ap.add_argument("--json", type=Path, default=None, help="write the numbers here")
    ap.add_argument("--markerservo", default=MARKERSERVO, help="the command to time")
    a = ap.parse_args()
    ms = a.markerservo
    out = a.out or Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    out.mkdir(parents=True, exist_ok=True)
    n, dur = a.runs, f"{a.duration:g}"
    sensing = ["--ideal"] if a.ideal else []
    info = machine()
    print(f"machine: {info}\n{n} chase runs (scene chase, {'ideal' if a.ideal else 'realistic'} "
          f"sensing, seeds 0:{n}, "
          f"at most {dur} s simulated each; load average now {load()})", flush=True)  # fmt: skip
    cli_dirs = [out / "cli" / f"{i:04d}" for i in range(n)]
    phases = [timed(f"(a) {n} separate `markerservo sim chase --no-video` runs", [
        [ms, "sim", "chase", "--seed", str(i), "--no-video", "--duration", dur, *sensing,
         "--out", str(d)] for i, d in enumerate(cli_dirs)])]  # fmt: skip
    sweeps = {"jobs1": ["--jobs", "1"], "jobs2": ["--jobs", "2"]}
    if a.ray:
        sweeps["ray2"] = ["--jobs", "2", "--backend", "ray"]
    labels = {"jobs1": "(b) sweep --jobs 1", "jobs2": "(c) sweep --jobs 2",
              "ray2": "(d) sweep --jobs 2 --backend ray (local instance)"}  # fmt: skip
    for key, extra in sweeps.items():
        phases.append(timed(labels[key], [[ms, "sweep", "chase", "--seeds", f"0:{n}",
                                          "--duration", dur, *sensing, *extra, "--out", str(out / key)]]))  # fmt: skip
    tables = {k: rows(out / k / "runs.csv") for k in sweeps}
    identical = all(t == tables["jobs1"] for t in tables.values())
    consistent = same_runs(cli_dirs, tables["jobs1"])
    wall = {p["label"][:3]: p["wall_s"] for p in phases}
    result = {
        "machine": info, "runs": n, "duration_s": a.duration, "phases": phases,
        "sensing": "ideal" if a.ideal else "realistic",
        "speedup_batch_vs_separate_cli": wall["(a)"] / wall["(b)"],
        "speedup_jobs2_vs_jobs1": wall["(b)"] / wall["(c)"],
        "cpu_ratio_separate_cli_vs_batch": phases[0]["cpu_s"] / phases[1]["cpu_s"],
        "tables_identical": identical, "cli_runs_match_table": consistent,
        "opencv_threads": {"sweep": 1, "separate_cli": info["opencv_default_threads"]},
        "successes": sum(r["success"] == "1" for r in tables["jobs1"]),
    }  # fmt: skip
    if a.ray:
        result["speedup_ray2_vs_jobs1"] = wall["(b)"] / wall["(d)"]
    print(
        f"in-process batching (b) vs {n} separate CLI runs (a): "
        f"{result['speedup_batch_vs_separate_cli']:.2f}x (goal >= 2.5x)"
    )
    print(
        f"CPU time of the {n} separate runs / the --jobs 1 sweep: "
        f"{result['cpu_ratio_separate_cli_vs_batch']:.2f}x"
    )
    print(f"--jobs 2 (c) vs --jobs 1 (b): {result['speedup_jobs2_vs_jobs1']:.2f}x (goal >= 1.8x)")
    if a.ray:
        print(f"ray --jobs 2 (d) vs --jobs 1 (b): {result['speedup_ray2_vs_jobs1']:.2f}x")
    print(f"tables equal without wall-clock columns: {identical}; separate runs with the "
          f"table's success and true errors: {consistent}/{n}; successes "
          f"{result['successes']}/{n}")  # fmt: skip
    if a.json is not None:
        a.json.write_text(json.dumps(result, indent=1) + "\n")
    if a.out is None:
        shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    main()
