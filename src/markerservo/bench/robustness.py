"""``bench robustness``: every behaviour over random starts under realistic sensing, success
by the ground-truth judges (``sim.evaluation``), never by what the behaviour believes.

Each run draws its own start and its own sensing (``sim.sensing.REALISTIC``: calibration
from rendered chessboard views, mount and marker-size errors, latency, exposure blur, noise,
JPEG, changing light, odometry slip, drift and scale error), seeded:

* ``chase``: the marker anywhere within 1.5 m of the centre of a 9 x 9 m room, the robot 0.5-2.5 m in front of its face
  (within 40 deg of its normal) with any heading (it may have to search first);
* ``search-and-stop``: scene ``search``, the robot anywhere in a 1.2 x 1.2 m square, any
  heading;
* ``pick-and-follow``: scene ``robomaster_pick``, the start jittered by +-0.15 m and +-20 deg;
* ``overhead-nav``: a random arena with a path (``sim.arenas.random_layout``), the
  overhead camera at 15 fps.

Then the curves the issue asks for: chase's success against the exposure time (0-40 ms)
and against the image latency (0-300 ms), each other figure drawn as usual, *before* (the
search turning without pause, as it did) and *after* the fixes (stop-and-look search).
Runs go to ``--jobs`` processes (default: the cores); each result is determined by its seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from markerservo.bench.results import SuiteOutput, Table, new_figure, save_figure

BEHAVIOURS = ("chase", "search-and-stop", "pick-and-follow", "overhead-nav")
DURATION_S = {"chase": 60.0, "search-and-stop": 40.0, "pick-and-follow": 80.0,
              "overhead-nav": 90.0}  # fmt: skip
CAMERA = {"chase": "front", "search-and-stop": "front", "pick-and-follow": "arm",
          "overhead-nav": "overhead"}  # fmt: skip
GOAL_MARKERS = {"chase": (0,), "search-and-stop": (0,), "pick-and-follow": (55, 56, 57),
                "overhead-nav": (1,)}  # fmt: skip
EXPOSURES_S = (0.0, 0.01, 0.02, 0.03, 0.04)
LATENCIES_S = (0.0, 0.05, 0.1, 0.2, 0.3)
# chase as it was before the fixes: the search turned without pausing for sharp frames
BEFORE = {"search_look_s": 0.0}
SEED0 = 5000  # robustness seeds start here (control uses 1000-, the tests 0-)
Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Job:
    behaviour: str
    seed: int
    profile: str = "realistic"
    pinned: Mapping[str, float] = field(default_factory=dict)
    params: Mapping[str, Any] = field(default_factory=dict)
    tag: str = "main"


def chase_start(seed: int) -> dict[str, Any]:
    """Scene overrides: the marker at a random place (within 1.5 m of the centre) and facing
    in a 9 x 9 m room, the robot 0.5-2.5 m in front of its face (within 40 deg of its
    normal; always inside the room), any heading."""
    rng = np.random.default_rng(seed)
    mx, my = rng.uniform(-1.5, 1.5, 2)
    facing = rng.uniform(-math.pi, math.pi)
    distance = rng.uniform(0.5, 2.5)
    off = facing + rng.uniform(-math.radians(40), math.radians(40))
    rx, ry = mx + distance * math.cos(off), my + distance * math.sin(off)
    heading = math.atan2(my - ry, mx - rx) - rng.uniform(-math.pi, math.pi)
    return {
        "room": {"size": [9.0, 9.0], "center": [0.0, 0.0]},
        "robots": {"tb3": {"pose": [rx, ry, math.degrees(heading)]}},
        "markers": [{"id": 0, "size": 0.10, "upright": {
            "x": float(mx), "y": float(my), "z": 0.10, "facing_deg": math.degrees(facing)}}],
    }  # fmt: skip


def _world(job: Job) -> Any:
    from markerservo.bench.control import random_start
    from markerservo.sim.arenas import random_layout
    from markerservo.sim.scene import load_scene
    from markerservo.sim.sensing import apply_profile, profile_named
    from markerservo.sim.world import World

    profile = profile_named(job.profile)
    if profile is not None and job.pinned:
        profile = profile.pin(**job.pinned)
    if job.behaviour == "overhead-nav":
        scene = random_layout(job.seed).scene(overhead_fps=15.0)
    elif job.behaviour == "chase":
        scene = load_scene("chase", chase_start(job.seed))
    else:
        name, pose = random_start(job.behaviour, np.random.default_rng(job.seed))
        robot = "robomaster" if name == "robomaster_pick" else "tb3"
        scene = load_scene(name, {"robots": {robot: {"pose": pose}}})
    sensing = None if profile is None else apply_profile(scene, profile, job.seed)
    return World(scene, seed=job.seed, sensing=sensing)


def _start_distance(world: Any, behaviour: str) -> float:
    truth = world.truth()
    r = truth.robots[world.controlled]
    d = [math.hypot(T[0, 3] - r.x, T[1, 3] - r.y)
         for mid, T in truth.marker_poses.items() if mid in GOAL_MARKERS[behaviour]]  # fmt: skip
    return min(d, default=math.nan)


def one_run(job: Job) -> dict[str, Any]:
    """One judged run (in a worker process)."""
    from markerservo.runner import RunConfig, run

    world = _world(job)
    start_distance = _start_distance(world, job.behaviour)
    cfg = RunConfig(job.behaviour, f"robustness_{job.behaviour}", seed=job.seed,
                    duration=DURATION_S[job.behaviour], out_dir=None, params=dict(job.params))  # fmt: skip
    m = run(cfg, world=world).metrics
    cam = m.get("sensing", {}).get(CAMERA[job.behaviour], {})
    if job.behaviour == "overhead-nav":
        e_d, e_th = m.get("final_position_error_m"), m.get("final_heading_error_deg")
    elif job.behaviour == "search-and-stop":  # stopped with the marker this far off-axis
        e_d, e_th = math.nan, m.get("true_final_bearing_deg")
    else:
        e_d, e_th = m.get("true_final_distance_error_m"), m.get("true_final_heading_error_deg")
    return {
        "behaviour": job.behaviour, "seed": job.seed, "tag": job.tag,
        "pinned": dict(job.pinned), "params": dict(job.params),
        "success": bool(m["success"]), "behaviour_success": bool(m["behaviour_success"]),
        "judge": m.get("judge", ""), "state": m.get("state"), "sim_time_s": m.get("sim_time_s"),
        "final_distance_error_m": _num(e_d), "final_heading_error_deg": _num(e_th),
        "release_distance_m": _num(m.get("true_release_distance_m")),
        "collisions": m.get("collisions", 0), "start_distance_m": start_distance,
        "latency_s": cam.get("latency_s", 0.0), "exposure_s": cam.get("exposure_s", 0.0),
        "noise_sigma": cam.get("noise_sigma", 0.0),
        "calibration_error_px": cam.get("calibration_error_px", 0.0),
        "mount_angle_deg": cam.get("mount_angle_deg", 0.0),
        "marker_size_error": m.get("sensing", {}).get("marker_size_error_max", 0.0),
    }  # fmt: skip


def _num(v: Any) -> float:
    return float(v) if isinstance(v, int | float) and math.isfinite(v) else math.nan


def run_jobs(
    jobs: list[Job], workers: int | None = None, progress: Progress | None = None
) -> list[dict[str, Any]]:
    """Each job in a worker process (``batch.backends``: the same rows as in one process,
    seeds decide); ``progress(done, total)`` after each run."""
    from markerservo.batch.backends import LocalBackend, run_ordered

    return run_ordered(LocalBackend(workers or 0), one_run, jobs, progress)


def plan(quick: bool, runs: int | None, profile: str) -> list[Job]:
    n = runs if runs is not None else (1 if quick else 50)
    jobs = [Job(b, SEED0 + i, profile) for b in BEHAVIOURS for i in range(n)]
    k = 1 if quick else max(1, min(10, n))  # runs per point of the curves
    for tag, params in (("before", BEFORE), ("after", {})):
        for x in EXPOSURES_S[-1:] if quick else EXPOSURES_S:
            jobs += [Job("chase", SEED0 + 500 + i, profile, {"exposure_s": x}, params, tag)
                     for i in range(k)]  # fmt: skip
        for x in LATENCIES_S[-1:] if quick else LATENCIES_S:
            jobs += [Job("chase", SEED0 + 600 + i, profile, {"latency_s": x}, params, tag)
                     for i in range(k)]  # fmt: skip
    return jobs


def _pair(s: dict[str, float], f: str, unit: str = "") -> str:
    if not math.isfinite(s["median"]):
        return "—"
    return f"{s['median']:{f}} / {s['max']:{f}}{unit}"


def _spread(v: list[float]) -> dict[str, float]:
    a = np.abs(np.asarray([x for x in v if math.isfinite(x)]))
    if a.size == 0:
        return {"median": math.nan, "max": math.nan}
    return {"median": float(np.median(a)), "max": float(np.max(a))}


def summarise(rows: list[dict[str, Any]], profile: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for b in BEHAVIOURS:
        rs = [r for r in rows if r["behaviour"] == b and r["tag"] == "main"]
        if not rs:
            continue
        wins = [r for r in rs if r["success"]]
        out[b] = {
            "runs": len(rs), "successes": len(wins), "profile": profile,
            "success_rate": len(wins) / len(rs),
            "behaviour_believed": sum(r["behaviour_success"] for r in rs),
            "final_distance_error_m": _spread([r["final_distance_error_m"] for r in wins]),
            "final_heading_error_deg": _spread([r["final_heading_error_deg"] for r in wins]),
            "release_distance_m": _spread([r["release_distance_m"] for r in wins]),
            "failures": [{"seed": r["seed"], "judge": r["judge"]} for r in rs if not r["success"]],
        }  # fmt: skip
    curves: dict[str, Any] = {}
    for key, xs in (("exposure_s", EXPOSURES_S), ("latency_s", LATENCIES_S)):
        for tag in ("before", "after"):
            pts = []
            for x in xs:
                rs = [r for r in rows if r["tag"] == tag and r["pinned"].get(key) == x]
                if rs:
                    pts.append(
                        {key: x, "runs": len(rs), "successes": sum(r["success"] for r in rs)}
                    )
            if pts:
                curves[f"chase_{key}_{tag}"] = pts
    return {"behaviours": out, "curves": curves}


def run(quick: bool, out: Path, runs: int | None = None, profile: str = "realistic",
        jobs: int | None = None, progress: Progress | None = None) -> SuiteOutput:  # fmt: skip
    rows = run_jobs(plan(quick, runs, profile), jobs, progress)
    summary = summarise(rows, profile)
    t = Table(f"robustness: success by the ground-truth judges, {profile} sensing",
              ["behaviour", "runs", "successes", "believed", "final distance error median / max",
               "final heading error (search: marker bearing) median / max (deg)"])  # fmt: skip
    for b, e in summary["behaviours"].items():
        dist = e["release_distance_m"] if b == "pick-and-follow" else e["final_distance_error_m"]
        head = e["final_heading_error_deg"]
        unit = "m to the Thymio" if b == "pick-and-follow" else "m"
        t.add(b, e["runs"], e["successes"], e["behaviour_believed"],
              _pair(dist, ".3f", f" {unit}"), _pair(head, ".1f"))  # fmt: skip
    c = Table("robustness: chase success against exposure and latency (before / after the fixes)",
              ["figure", "value", "before", "after"])  # fmt: skip
    for key in ("exposure_s", "latency_s"):
        before = {p[key]: p for p in summary["curves"].get(f"chase_{key}_before", [])}
        after = {p[key]: p for p in summary["curves"].get(f"chase_{key}_after", [])}
        for x in sorted(set(before) | set(after)):
            fmt = lambda p: f"{p['successes']}/{p['runs']}" if p else "—"  # noqa: E731
            c.add(
                key.replace("_s", " (ms)"), round(1000 * x), fmt(before.get(x)), fmt(after.get(x))
            )
    data = {"profile": profile, **summary["behaviours"], "curves": summary["curves"], "rows": rows}
    return SuiteOutput(data, [t, c], [_plot(rows, out), _plot_curves(summary["curves"], out)])


FIGURES = (("exposure_s", "exposure (ms)", 1000.0), ("latency_s", "image latency (ms)", 1000.0),
           ("calibration_error_px", "calibration error (px)", 1.0),
           ("start_distance_m", "start distance to the goal (m)", 1.0))  # fmt: skip


def _plot(rows: list[dict[str, Any]], out: Path) -> str:
    """Success rate against each perturbation's strength, per behaviour (quartile bins)."""
    fig, axes = new_figure(2, 2, (11.0, 7.0))
    main = [r for r in rows if r["tag"] == "main"]
    for ax, (key, label, scale) in zip(axes.flat, FIGURES, strict=True):
        for j, b in enumerate(BEHAVIOURS):
            rs = [r for r in main if r["behaviour"] == b and math.isfinite(r[key])]
            if not rs:
                continue
            v = np.asarray([r[key] * scale for r in rs])
            ok = np.asarray([r["success"] for r in rs], dtype=float)
            edges = np.unique(np.quantile(v, [0, 0.25, 0.5, 0.75, 1.0]))
            if edges.size < 2:
                ax.plot(v.mean(), ok.mean() - 0.012 * j, "o", color=f"C{j}", label=b)
                continue
            idx = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, edges.size - 2)
            xs = [(edges[i] + edges[i + 1]) / 2 for i in range(edges.size - 1) if (idx == i).any()]
            ys = [ok[idx == i].mean() for i in range(edges.size - 1) if (idx == i).any()]
            # offset a little per behaviour: lines at the same rate would hide each other
            ax.plot(xs, np.asarray(ys) - 0.012 * j, "o-", color=f"C{j}", label=b)
        ax.set_xlabel(label)
        ax.set_ylabel("success rate (judged)")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("success against each perturbation (quartile bins; lines offset by 1 %)")
    return save_figure(fig, out, "robustness.png")


def _plot_curves(curves: dict[str, Any], out: Path) -> str:
    fig, axes = new_figure(2, 1, (11.0, 3.8))
    for ax, key, label in ((axes[0, 0], "exposure_s", "exposure (ms)"),
                           (axes[0, 1], "latency_s", "image latency (ms)")):  # fmt: skip
        for tag, style in (("before", "s--"), ("after", "o-")):
            pts = curves.get(f"chase_{key}_{tag}", [])
            if pts:
                ax.plot([1000 * p[key] for p in pts], [p["successes"] / p["runs"] for p in pts],
                        style, label=f"{tag} the fixes")  # fmt: skip
        ax.set_xlabel(label)
        ax.set_ylabel("chase success rate (judged)")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("chase under realistic sensing, one figure pinned")
    return save_figure(fig, out, "robustness_curves.png")
