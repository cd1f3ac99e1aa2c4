"""``markerservo sweep BEHAVIOUR``: many simulated runs over a grid (or a seeded random
sample) of scenes, seeds and behaviour parameters, in parallel worker processes or on a
Ray cluster, into one table with a summary and plots (``markerservo.batch``).

Only typer, rich and the standard library at the top: ``markerservo --help`` imports this
module, and the simulator, NumPy, matplotlib and Ray load when a sweep runs.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console

if TYPE_CHECKING:
    from collections.abc import Mapping

    from markerservo.batch.plan import RunSpec, SweepSpec

err = Console(stderr=True, highlight=False, soft_wrap=True)
out_console = Console(highlight=False, width=None if sys.stdout.isatty() else 160)

# the first paragraph is what ``markerservo --help`` lists
SHORT_HELP = (
    "Run a behaviour many times in the simulator over seeds, scenes and parameter "
    "values, in parallel; one table of the runs, a summary and plots."
)
_WHAT = """Every combination of --scene, --param values and --seeds (or --sample N of them,
drawn with --random-seed) runs on --jobs worker processes or a Ray cluster. Writes
OUT/runs.csv and runs.json (one row per run, sorted by run index; units in the column
names), summary.json (success rate with a 95 % Wilson interval, median and 90th percentile
of the true errors, overall and per swept value) and success_vs_NAME.png /
error_vs_NAME.png per swept parameter. Ctrl-C stops the workers and writes the runs
finished so far (marked incomplete; exit 130)."""
_EXAMPLES = """Examples:

  markerservo sweep chase --seeds 0:200 --jobs 2 --out runs/sweep

  markerservo sweep chase --seeds 0:20 -p k_lin=0.3,0.5,1.0 -p d_desired=0.2:0.5:4

  markerservo sweep chase --seeds 0:1000 -p k_ang=0.5:2.0 --sample 100 --random-seed 1

  markerservo sweep chase --seeds 0:50 --backend ray --address 10.0.0.5:6379"""
# typer keeps a paragraph's line breaks: each one is a single line, the terminal wraps it
HELP = "\n\n".join((SHORT_HELP, " ".join(_WHAT.split()), _EXAMPLES))


def _scenes(behaviour: str, given: list[str] | None) -> tuple[str, ...]:
    """Each --scene (repeated or comma-separated), checked now: a scene file by its
    absolute path, which a worker in another directory finds too."""
    from markerservo.cli.simrun import DEFAULT_SCENES
    from markerservo.sim.scene import load_scene

    names = [s.strip() for g in (given or [DEFAULT_SCENES[behaviour]]) for s in g.split(",")]
    out: list[str] = []
    for n in names:
        if not n:
            continue
        load_scene(n)
        p = Path(n)
        out.append(str(p.resolve()) if p.suffix in (".yaml", ".yml") and p.is_file() else n)
    if len(set(out)) != len(out):
        raise _error(f"--scene {','.join(names)}: a scene is given twice; give each once")
    return tuple(out)


def _error(message: str) -> Exception:
    from markerservo.errors import MarkerServoError

    return MarkerServoError(message)


def _spec(behaviour: str, scene: list[str] | None, seeds: str, param: list[str] | None,
          sample: int | None, random_seed: int, duration: float, full_duration: bool,
          ideal: bool | None, figures: bool) -> SweepSpec:  # fmt: skip
    import math

    from markerservo.batch.plan import SweepSpec, behaviour_name, parse_axes, parse_seeds

    name = behaviour_name(behaviour)
    if not (math.isfinite(duration) and duration > 0):
        raise _error(f"--duration {duration}: give a positive number of simulated seconds")
    return SweepSpec(
        name, _scenes(name, scene), parse_seeds(seeds), parse_axes(name, param or []),
        sample, random_seed, duration,
        None if ideal is None else ("ideal" if ideal else "realistic"),
        None if full_duration else 2.0, figures,
    )  # fmt: skip


def _describe(spec: SweepSpec, n: int, where: str, out: Path) -> str:
    from markerservo.batch.plan import compact_seeds

    parts = [f"scene {', '.join(Path(s).name for s in spec.scenes)}",
             f"seeds {compact_seeds(spec.seeds)}"]  # fmt: skip
    for a in spec.axes:
        parts.append(f"{a.name} {a.low:g}..{a.high:g} drawn" if a.is_range
                     else f"{a.name} x{len(a.values)}")  # fmt: skip
    sample = f", a sample drawn with --random-seed {spec.random_seed}" if spec.sample else ""
    return f"sweep: {n} runs of {spec.behaviour} ({'; '.join(parts)}{sample}) on {where} -> {out}/"


def _outcome_text(row: Mapping[str, Any]) -> str:
    from rich.markup import escape

    if row.get("error"):
        return f"[red]error[/] {escape(str(row['error']))}"
    text = "[green]success[/]" if row.get("success") else "[red]no success[/]"
    e_d, e_th = row.get("true_final_distance_error_m"), row.get("true_final_heading_error_deg")
    if isinstance(e_d, float) and isinstance(e_th, float):
        text += f" {100 * e_d:+.1f} cm {e_th:+.1f}°"
    return text


class _Progress:
    """One line on stderr per finished run: which, how it ended, the time left."""

    def __init__(self, runs: list[RunSpec]) -> None:
        self.runs = runs
        self.t0 = time.monotonic()

    def __call__(self, row: Mapping[str, Any], done: int, total: int) -> None:
        elapsed = time.monotonic() - self.t0
        left = elapsed / done * (total - done)
        from rich.markup import escape

        params = escape(" ".join(f"{k}={v}" for k, v in self.runs[row["index"]].params.items()))
        err.print(
            f"[{done:>{len(str(total))}}/{total}] run {row['index']} seed {row['seed']}"
            f"{' ' + params if params else ''}: {_outcome_text(row)} "
            f"({elapsed:.0f} s, ~{left:.0f} s left)", markup=True,
        )  # fmt: skip


def _rate(g: Mapping[str, Any]) -> str:
    lo, hi = g["wilson_95"]
    if g["runs"] == 0:
        return "—"
    return f"{g['successes']}/{g['runs']} = {100 * g['success_rate']:.0f} % ({100 * lo:.0f}-{100 * hi:.0f} %)"


def _print_summary(summary: Mapping[str, Any]) -> None:
    from rich.markup import escape
    from rich.table import Table

    from markerservo.batch.table import LABELS, STAT_COLUMNS

    stats = [c for c in STAT_COLUMNS if summary.get(c, {}).get("n")]
    t = Table(title="sweep: success judged on ground truth (95 % Wilson interval); "
              "errors |median| / p90 over every run", title_justify="left")  # fmt: skip
    for c in ("swept", "value", "success"):
        t.add_column(c, justify="left" if c != "success" else "right")
    for c in stats:
        t.add_column(LABELS.get(c, c), justify="right")

    def cells(g: Mapping[str, Any]) -> list[str]:
        out = [_rate(g)]
        for c in stats:
            s = g.get(c, {})
            out.append(f"{s['median']:.3g} / {s['p90']:.3g}" if s.get("n") else "—")
        return out

    t.add_row("all", "", *cells(summary))
    for name, gs in summary["by_param"].items():
        for g in gs:
            t.add_row(escape(name), escape(str(g["label"])), *cells(g))
    out_console.print(t)


def _finish(spec: SweepSpec, outcome: Any, out: Path, backend: str, jobs: int) -> None:
    from markerservo import signals
    from markerservo.batch.plots import write_plots
    from markerservo.batch.table import RUNS_CSV, RUNS_JSON, SUMMARY_JSON, write_results

    extra = {"backend": backend, "jobs": jobs or None, "interrupted": outcome.interrupted}
    with signals.held():  # a second Ctrl-C waits until the table is whole
        summary = write_results(out, spec, outcome.rows, outcome.planned, extra)
    files = [RUNS_CSV, RUNS_JSON, SUMMARY_JSON, *write_plots(spec, outcome.rows, out)]
    if outcome.rows:
        _print_summary(summary)
    if summary["errors"]:
        err.print(f"[yellow]warning:[/] {summary['errors']} run(s) raised an error; see the "
                  f"error column of {out / RUNS_CSV}", markup=True)  # fmt: skip
    if outcome.interrupted:
        err.print(f"interrupted after {len(outcome.rows)} of {outcome.planned} runs; "
                  f"{out}/ holds those (complete: false): {', '.join(files)}")  # fmt: skip
        raise typer.Exit(130)
    err.print(f"wrote {len(files)} files to {out}/: {', '.join(files)}")


def register(app: typer.Typer) -> None:
    """Add the ``sweep`` command to the root app."""

    @app.command("sweep", help=HELP, no_args_is_help=True)
    def sweep_command(
        behaviour: Annotated[str, typer.Argument(
            metavar="BEHAVIOUR", help="chase | search-and-stop | pick-and-follow | overhead-nav")],
        scene: Annotated[list[str] | None, typer.Option(
            help="Built-in scene or scene file; repeat it (or separate by commas) to sweep "
            "scenes. Default: the behaviour's scene, as sim uses.")] = None,
        seeds: Annotated[str, typer.Option(
            help="Seeds: START:STOP (STOP excluded), a list 1,5,9 or a mix.")] = "0:10",
        param: Annotated[list[str] | None, typer.Option(
            "--param", "-p", help="Behaviour parameter to sweep: NAME=V1,V2,... (a list), "
            "NAME=LOW:HIGH:COUNT (evenly spaced) or NAME=LOW:HIGH (drawn per run; needs "
            "--sample). A list of a tuple parameter is bracketed: box_ids=[55,56],[57]. "
            "markerservo params BEHAVIOUR lists them.")] = None,
        sample: Annotated[int | None, typer.Option(
            min=1, help="Run N runs drawn from the grid (distinct) instead of all of it.")] = None,
        random_seed: Annotated[int, typer.Option(
            min=0, help="Seed of the --sample draw (same seed, same sample).")] = 0,
        duration: Annotated[float, typer.Option(help="Simulated seconds at most per run.")] = 60.0,
        full_duration: Annotated[bool, typer.Option(
            help="Keep each run going after its goal (default: stop 2 s after it).")] = False,
        jobs: Annotated[int | None, typer.Option(
            min=1, help="Runs at a time: worker processes (default: the cores), or Ray tasks "
            "in flight (default: as the cluster schedules).")] = None,
        backend: Annotated[str, typer.Option(
            metavar="local|ray", help="local: worker processes on this machine; ray: a Ray "
            "cluster (pip install 'markerservo[ray]').")] = "local",
        address: Annotated[str | None, typer.Option(
            help="Ray cluster HOST:PORT (--backend ray; default: a local Ray instance).")] = None,
        ideal: Annotated[bool | None, typer.Option(
            "--ideal/--realistic", show_default=False,
            help="Sensing profile, as for sim (default: realistic for built-in scenes).")] = None,
        figures: Annotated[bool, typer.Option(
            "--figures", help="Also write each run's run directory (OUT/runs/NNNN/: figures, "
            "video, metrics; on a Ray cluster, on the node that ran it); slower.")] = False,
        out: Annotated[Path, typer.Option(help="Folder for the table, summary and plots.")] = Path(
            "runs/sweep"),
    ) -> None:  # fmt: skip
        from markerservo.batch.backends import default_jobs, make_backend
        from markerservo.batch.plan import all_runs

        spec = _spec(behaviour, scene, seeds, param, sample, random_seed, duration,
                     full_duration, ideal, figures)  # fmt: skip
        runner = make_backend(backend, jobs or 0, address)
        runs = all_runs(spec)
        from markerservo.batch.execute import execute, with_run_dirs

        runs = with_run_dirs(runs, out)
        out.mkdir(parents=True, exist_ok=True)
        # imported once here: forked workers start with it (and Ray's import it once each)
        import markerservo.runner  # noqa: F401

        n = len(runs)
        workers = min(jobs or default_jobs(), n)
        where = ((f"{workers} local worker processes" if workers > 1 else "this process")
                 if backend == "local" else f"Ray ({address or 'a local instance'})")  # fmt: skip
        err.print(_describe(spec, n, where, out))
        outcome = execute(runner, runs, _Progress(runs))
        _finish(spec, outcome, out, backend, workers if backend == "local" else jobs or 0)
