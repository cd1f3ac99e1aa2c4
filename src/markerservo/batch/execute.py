"""Run a sweep's plan on a backend and collect its rows: the one piece that touches the
simulator (``run_one``, in a worker) and the loop that gathers results as they finish."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from markerservo import signals
from markerservo.batch.backends import Backend
from markerservo.batch.plan import RunSpec
from markerservo.batch.table import row_of

OnRow = Callable[[Mapping[str, Any], int, int], None]


def run_one(run: RunSpec) -> dict[str, Any]:
    """One run (in a worker): its table row. A run that raises is a row with ``error``
    set, not the end of the sweep; one interrupted in this process (Ctrl-C with
    ``--jobs 1``) ends the sweep, and its half run is no row."""
    from markerservo.runner import RunConfig
    from markerservo.runner import run as simulate

    t0 = time.monotonic()
    cfg = RunConfig(
        behavior=run.behaviour, scene=run.scene, seed=run.seed, duration=run.duration,
        out_dir=Path(run.out_dir) if run.out_dir is not None else None,
        video=run.out_dir is not None, params=dict(run.params), settle_s=run.settle_s,
        profile=run.profile,
    )  # fmt: skip
    try:
        result = simulate(cfg)
    except Exception as exc:  # a bad run is recorded; the others still run
        why = " ".join(str(exc).split())  # one line in the table and the progress
        return row_of(run, {}, time.monotonic() - t0, error=f"{type(exc).__name__}: {why}")
    if result.interrupted:
        raise KeyboardInterrupt
    return row_of(run, result.metrics, time.monotonic() - t0)


def with_run_dirs(runs: Sequence[RunSpec], out: Path) -> list[RunSpec]:
    """Each run's directory (``--figures``) as an absolute path under ``out``: a worker's
    working directory may differ (a Ray node)."""
    root = out.resolve()
    return [dataclasses.replace(r, out_dir=str(root / r.out_dir)) if r.out_dir else r
            for r in runs]  # fmt: skip


@dataclass
class Outcome:
    rows: list[dict[str, Any]]  # by run index
    planned: int
    interrupted: bool = False


def execute(
    backend: Backend, runs: Sequence[RunSpec], on_row: OnRow | None = None,
    fn: Callable[[RunSpec], dict[str, Any]] = run_one,
) -> Outcome:  # fmt: skip
    """Every run on ``backend``; Ctrl-C (or SIGTERM, SIGHUP) stops the workers and returns
    the rows finished so far, ``interrupted`` set."""
    rows: list[dict[str, Any]] = []
    interrupted = False
    try:
        with closing(backend.run(fn, runs)) as results:
            for _i, row in results:
                # an interrupt lands while runs run, never between a row and its progress
                # line, nor halfway through the line (rich would write it again); one a
                # pool's thread takes waits as well (``signals.held``)
                with signals.held():
                    rows.append(row)
                    if on_row is not None:
                        on_row(row, len(rows), len(runs))
    except KeyboardInterrupt:
        interrupted = True
    rows.sort(key=lambda r: int(r["index"]))
    return Outcome(rows, len(runs), interrupted)
