"""``bench speed`` (issue 16): where the real loop's time goes, and each stage's ratio to
its OpenCV floor, measured side by side in one run.

- **loop**: ``runner.run`` itself (chase_moving, 640x480, realistic sensing, detection,
  no video, no report), OpenCV on one thread. Plain runs give the real-time factor;
  instrumented runs (``bench.profiler``), alternating with them, split each camera frame
  into render, detection, pose, world (the step without its render) and the rest (loop,
  behaviour, limits, observers), each beside the time of the OpenCV calls inside it.
- **start-up**: the CPU time of ``markerservo --help`` in a fresh process.

Every frame is counted once: per-frame figures divide by the frames the camera delivered.
"""

from __future__ import annotations

import math
import os
import resource
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

from markerservo.bench.profiler import Profile, instrument
from markerservo.bench.results import SuiteOutput, Table, new_figure, save_figure
from markerservo.bench.timing import fix_threads

STAGES = ("render", "detection", "pose", "world", "rest")
LOOP_GOAL_RTF = 30.0  # x real time, the goal on a quiet machine
LOOP_GOAL_FLOOR = 1.4  # per-frame cost / its OpenCV calls
HELP_GOAL_CPU_S = 0.4


def _config(duration: float, profile: str) -> Any:
    from markerservo.runner import RunConfig

    return RunConfig("chase", "chase_moving", seed=0, duration=duration, out_dir=None,
                     video=False, settle_s=None, profile=profile)  # fmt: skip


def _stage_targets() -> list[tuple[object, str, str]]:
    import markerservo.perception as perception
    import markerservo.runner as runner
    from markerservo.markers import Detector
    from markerservo.sim.world import World

    return [(runner, "step_world", "rest"), (World, "step", "world"),
            (World, "render_camera", "render"), (perception, "detect_roi", "detection"),
            (Detector, "detect", "detection"), (Detector, "detect_regions", "detection"),
            (perception, "estimate_pose", "pose")]  # fmt: skip


def profiled_run(duration: float, profile: str) -> tuple[Profile, int, dict[str, Any]]:
    """One instrumented run: its profile, the camera frames it rendered, its metrics."""
    from markerservo.runner import run

    with instrument(_stage_targets()) as prof:
        m = run(_config(duration, profile)).metrics
    frames = prof.calls["render"]
    missing = [s for s in STAGES if prof.calls.get(s, 0) == 0]
    if missing or frames == 0:  # a renamed function would otherwise read as free
        raise RuntimeError(f"stages never ran: {missing or ['render']}; update _stage_targets")
    return prof, frames, m


def plain_run(duration: float, profile: str) -> float:
    """Real-time factor of one uninstrumented run (its loop, as ``runner`` measures it)."""
    from markerservo.runner import run

    return float(run(_config(duration, profile)).metrics["real_time_factor"])


def help_cpu_s() -> float:
    """CPU seconds (user + system) of ``markerservo --help`` in a new process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-m", "markerservo", "--help"], check=True,
                   stdout=subprocess.DEVNULL)  # fmt: skip
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _merge(profiles: list[tuple[Profile, int]]) -> tuple[Profile, int]:
    total, frames = Profile(), 0
    for p, n in profiles:
        frames += n
        total.wrapper_s += p.wrapper_s
        for s, v in p.seconds.items():
            total.seconds[s] += v
        for s, v in p.opencv_s.items():
            total.opencv_s[s] += v
    return total, frames


def loop_table(prof: Profile, frames: int, profile: str) -> tuple[Table, dict[str, Any]]:
    per = prof.per(frames)
    t = Table(f"loop per camera frame, {profile} sensing (chase_moving 640x480, {frames} frames)",
              ["stage", "ms/frame", "OpenCV ms/frame", "x its floor", "share"])  # fmt: skip
    total = sum(per[s][0] for s in STAGES)
    floor = sum(per[s][1] for s in STAGES)
    rows = {}
    for s in STAGES:
        ms, cv = per[s]
        ratio = ms / cv if cv > 0 else math.inf
        rows[s] = {"ms": ms, "opencv_ms": cv, "ratio": ratio}
        t.add(s, f"{ms:.3f}", f"{cv:.3f}", f"{ratio:.2f}" if cv > 0 else "no OpenCV",
              f"{ms / total:.0%}")  # fmt: skip
    t.add("total", f"{total:.3f}", f"{floor:.3f}", f"{total / floor:.2f}", "100%")
    other = prof.opencv_s.get("other threads", 0.0) * 1e3 / frames
    data = {"stages": rows, "total_ms": total, "opencv_ms": floor, "ratio": total / floor,
            "wrapper_ms": 1e3 * prof.wrapper_s / frames, "other_threads_opencv_ms": other}  # fmt: skip
    return t, data


def measure_loop(profile: str, reps: int, duration: float) -> tuple[Table, dict[str, Any]]:
    """Plain and instrumented runs, alternating so that both meet the same machine."""
    plain: list[float] = []
    profiles: list[tuple[Profile, int]] = []
    for r in range(reps):
        order = ("plain", "profiled") if r % 2 == 0 else ("profiled", "plain")
        for kind in order:
            if kind == "plain":
                plain.append(plain_run(duration, profile))
            else:
                prof, frames, _m = profiled_run(duration, profile)
                profiles.append((prof, frames))
    prof, frames = _merge(profiles)
    table, loop = loop_table(prof, frames, profile)
    loop.update(real_time_factor=plain, real_time_factor_median=statistics.median(plain))
    return table, loop


def _plot(loops: dict[str, dict[str, Any]], out: Path) -> str:
    """Per profile, each stage's time per frame: its OpenCV calls solid, the Python around
    them hatched on top, so the distance to the floor shows as the hatched part."""
    fig, axes = new_figure(len(loops), 1, size=(5.2 * len(loops), 3.8))
    for ax, (profile, loop) in zip(axes.flat, loops.items(), strict=True):
        names = list(STAGES)
        cv = [loop["stages"][s]["opencv_ms"] for s in names]
        py = [loop["stages"][s]["ms"] - loop["stages"][s]["opencv_ms"] for s in names]
        ax.bar(names, cv, color="tab:blue", label="OpenCV calls (the floor)")
        ax.bar(names, py, bottom=cv, color="white", edgecolor="tab:blue", hatch="//",
               label="Python around them")  # fmt: skip
        ax.set_ylabel("ms per camera frame")
        ax.set_title(f"{profile}: {loop['total_ms']:.2f} ms/frame = {loop['ratio']:.2f}x "
                     f"its OpenCV calls, {loop['real_time_factor_median']:.1f}x real time",
                     fontsize=9)  # fmt: skip
        ax.legend(fontsize=8)
    fig.suptitle("the real loop (runner.run, chase_moving 640x480, 1 OpenCV thread)", fontsize=10)
    return save_figure(fig, out, "speed.png")


def run(quick: bool, out: Path) -> SuiteOutput:
    machine = fix_threads(1)
    reps, duration = (1, 4.0) if quick else (5, 20.0)
    # ideal: the scene as written (the baseline, one render a frame); realistic:
    # what `sim` runs by default (exposure blur renders each frame 4 times, JPEG, latency)
    ideal_t, ideal = measure_loop("ideal", reps, duration)
    real_t, real = measure_loop("realistic", reps, duration)
    rtf = ideal["real_time_factor_median"]
    helps = [help_cpu_s() for _ in range(3 if quick else 7)]
    help_s = statistics.median(helps)
    goals = Table("speed goals (issue 16)", ["what", "measured", "goal", "met"])
    goals.add("loop real-time factor, ideal (median of plain runs)", f"{rtf:.1f}x",
              f">= {LOOP_GOAL_RTF:g}x", "yes" if rtf >= LOOP_GOAL_RTF else "no")  # fmt: skip
    goals.add("per-frame cost / its OpenCV calls, ideal", f"{ideal['ratio']:.2f}",
              f"<= {LOOP_GOAL_FLOOR}", "yes" if ideal["ratio"] <= LOOP_GOAL_FLOOR else "no")  # fmt: skip
    goals.add("loop real-time factor, realistic", f"{real['real_time_factor_median']:.1f}x",
              "(reported)", "")  # fmt: skip
    goals.add("markerservo --help CPU (median)", f"{help_s:.2f} s", f"< {HELP_GOAL_CPU_S} s",
              "yes" if help_s < HELP_GOAL_CPU_S else "no")  # fmt: skip
    data = {"machine": machine, "load_average": list(os.getloadavg()), "reps": reps,
            "duration_s": duration, "loop_ideal": ideal, "loop_realistic": real,
            "help_cpu_s": helps, "help_cpu_s_median": help_s}  # fmt: skip
    notes = [machine,
             f"instrumentation: {ideal['wrapper_ms']:.3f} ms/frame (ideal) of wrapper calls, "
             "inside the Python part of the stages (the plain runs carry none)",
             "x its floor = the stage's time / the time of the OpenCV calls inside it"]  # fmt: skip
    figure = _plot({"ideal": ideal, "realistic": real}, out)
    return SuiteOutput(data, [ideal_t, real_t, goals], [figure], notes)
