"""``markerservo bench`` suites: one module per suite, each ``run(quick, out_dir) ->
SuiteOutput``; ``SUITES`` lists them in the order the CLI runs them.

Modules are imported when a suite runs (some pull in pupil-apriltags or the simulator).
"""

from __future__ import annotations

from importlib import import_module
from pathlib import Path

from markerservo.bench.results import (
    RESULTS_FILE,
    BenchOptions,
    Suite,
    SuiteOutput,
    Table,
    merge_results,
)
from markerservo.errors import MarkerServoError

_HELP = {
    "detect": "frames/s of ours vs OpenCV default vs AprilTag 3; recall on the real photos",
    "real": "hallway photos: sightings found and pose consistency vs OpenCV and AprilTag 3",
    "pose": "pose error vs distance and viewing angle; flip rate with and without tracking",
    "intrinsics": "distance error from wrong intrinsics, measured vs predicted (seed Q1)",
    "noise": "std of the estimated distance vs distance, size, resolution (seed Q2)",
    "lateral": "chasing a sideways-moving marker: P-law, PBVS, IBVS per gain (seed Q3)",
    "lighting": "detection rate and corner jitter vs lighting, noise, blur (seed Q4)",
    "control": "success rate and time-to-goal over randomised starts per behaviour",
    "robustness": "every behaviour over random starts under realistic sensing, judged",
    "peers": "our IBVS on ViSP's tutorial-ibvs-4pts and RVC3's IBVS example",
    "speed": "the real loop per stage beside its OpenCV floor; start-up; video; robots",
}


# the closed-loop suites take the sensing profile; robustness also the runs and workers
_OPTIONS = {"control": ("profile",), "lateral": ("profile",),
            "robustness": ("profile", "runs", "jobs", "progress")}  # fmt: skip


def _runner(name: str) -> Suite:
    def run(quick: bool, out: Path, options: BenchOptions) -> SuiteOutput:
        mod = import_module(f"markerservo.bench.{name}")
        kwargs = {k: getattr(options, k) for k in _OPTIONS.get(name, ())}
        result: SuiteOutput = mod.run(quick, out, **kwargs)
        return result

    return Suite(name, _HELP[name], run)


SUITES: dict[str, Suite] = {name: _runner(name) for name in _HELP}


def get_suites(names: list[str] | None) -> list[Suite]:
    """Suites by name (all when ``names`` is empty), in the registry's order."""
    if not names:
        return list(SUITES.values())
    unknown = [n for n in names if n not in SUITES]
    if unknown:
        raise MarkerServoError(
            f"unknown bench suite(s) {', '.join(unknown)}; choose from {', '.join(SUITES)}"
        )
    return [s for n, s in SUITES.items() if n in names]


__all__ = [
    "RESULTS_FILE",
    "SUITES",
    "BenchOptions",
    "Suite",
    "SuiteOutput",
    "Table",
    "get_suites",
    "merge_results",
]
