"""``markerservo sim BEHAVIOUR`` and ``markerservo demo``: closed-loop runs with a report."""

from __future__ import annotations

import functools
import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, NoReturn

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from markerservo import signals
from markerservo.cli.exits import ExitCode
from markerservo.errors import ParameterError

if TYPE_CHECKING:
    from markerservo.runner import RunConfig

console = Console(stderr=True, highlight=False)

# The built-in scene that reproduces each behaviour's seed set-up.
DEFAULT_SCENES: dict[str, str] = {
    "search-and-stop": "search",
    "chase": "chase",
    "pick-and-follow": "robomaster_pick",
    "overhead-nav": "overhead_arena",
}
DEMO_DIR = Path("runs/demo")


def parse_params(items: list[str] | None) -> dict[str, str]:
    """``--param k=v`` pairs; values stay strings, the behaviour coerces them to its types.

    A parameter given twice is an error: which of the two was meant would be a guess."""
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParameterError(f"-p takes NAME=VALUE, got {item!r}; e.g. -p v_max=0.2")
        if key in out:
            raise ParameterError(
                f"-p {key} is given twice ({key}={out[key]}, {key}={value.strip()}); give it once"
            )
        out[key] = value.strip()
    return out


def check_params(behavior: str, params: dict[str, str]) -> None:
    """Build the behaviour with ``params`` once, before anything is written: a bad value is
    one line naming it as it was typed, with its type ("-p v_max=fast: v_max (float) must
    be a number ..."); an unknown name says the nearest one and where the list is."""
    from markerservo.behaviors import make_behavior
    from markerservo.behaviors.base import param_specs, type_name
    from markerservo.cli.params import behaviour_params_type, unknown_parameter_hint

    cls = behaviour_params_type(behavior)
    specs = param_specs(cls)
    for name in params:
        if name not in specs:
            raise ParameterError(
                f"-p {name}={params[name]}: behaviour {behavior!r} has no parameter {name!r}; "
                + unknown_parameter_hint(behavior, name)
            )
    try:
        make_behavior(behavior, **params)
    except ParameterError as exc:
        if exc.name not in params or not exc.need:
            raise
        typed = f"-p {exc.name}={params[exc.name]}"
        kind = type_name(specs[exc.name])
        eg = f", e.g. -p {exc.name}={exc.example}" if exc.example else ""
        raise ParameterError(f"{typed}: {exc.name} ({kind}) {exc.need}{eg}", exc.name,
                             exc.need, exc.example) from exc  # fmt: skip


def run_and_report(cfg: RunConfig) -> dict[str, Any]:
    """Run with a progress bar, then print the verdict, the key numbers and the files."""
    from markerservo.runner import run

    duration = cfg.duration
    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed:5.1f}/{task.total:.0f} s sim"),
        TextColumn("{task.fields[state]}"),
        TimeElapsedColumn(),
    )
    with Progress(*columns, console=console, transient=False) as bar:
        task = bar.add_task(f"{cfg.behavior} in {cfg.scene}", total=duration, state="")
        result = run(cfg, progress=lambda t, s: bar.update(task, completed=t, state=s))
        bar.update(task, completed=min(duration, result.metrics.get("sim_time_s", duration)))
    m = result.metrics
    verdict = "[green]success[/]" if m.get("success") else "[red]no success[/]"
    if result.interrupted:
        verdict = "[yellow]interrupted[/]"
    console.print(f"{verdict}: {m.get('reason', '')}", markup=True)
    believed = m.get("behaviour_success")
    if not result.interrupted and believed is not None and believed != m.get("success"):
        console.print(
            f"[yellow]judged on ground truth:[/] the behaviour believed it "
            f"{'succeeded' if believed else 'failed'}; truly: {m.get('judge', '')}",
            markup=True,
        )
    ttg = m.get("time_to_goal_s")
    parts = [f"time to goal {ttg:.1f} s" if isinstance(ttg, float) else "time to goal: not reached"]
    e_d, e_th = m.get("true_final_distance_error_m"), m.get("true_final_heading_error_deg")
    if isinstance(e_d, float) and isinstance(e_th, float):
        parts.append(f"final errors (true) {e_d:+.3f} m, {e_th:+.1f}°")
    release = m.get("true_release_distance_m")
    if isinstance(release, float):
        parts.append(f"{m.get('box_moved')} put down {release:.2f} m from the Thymio")
    parts.append(f"{m.get('real_time_factor', 0):.1f}x real time")
    parts.append(f"{m.get('sensing', {}).get('profile', 'ideal')} sensing")
    console.print(" | ".join(parts))
    console.print(f"run directory: {cfg.out_dir}/ ({', '.join(m.get('files', []))})")
    return m


def _make_command(behavior: str) -> Any:
    def command(
        scene: Annotated[
            str | None, typer.Option(help="Built-in scene name or a scene YAML file.")
        ] = None,
        seed: Annotated[int, typer.Option(min=0, help="Random seed (same seed, same run).")] = 0,
        duration: Annotated[float, typer.Option(help="Simulated seconds at most.")] = 60.0,
        out: Annotated[
            Path | None, typer.Option(help="Run directory (default runs/BEHAVIOUR).")
        ] = None,
        no_video: Annotated[
            bool, typer.Option("--no-video", help="Skip video.mp4 (faster).")
        ] = False,
        realtime: Annotated[
            bool, typer.Option(help="Pace the simulation to the wall clock.")
        ] = False,
        full_duration: Annotated[
            bool, typer.Option(help="Keep running after the goal (default: stop 2 s after it).")
        ] = False,
        param: Annotated[
            list[str] | None, typer.Option("--param", "-p", help="Behaviour parameter NAME=VALUE.")
        ] = None,
        json_out: Annotated[
            bool, typer.Option("--json", help="Print metrics.json to stdout.")
        ] = False,
        view: Annotated[
            bool,
            typer.Option("--view", help="Show the live feed and error plots (needs a display)."),
        ] = False,
        record: Annotated[
            Path | None, typer.Option(help="Also record images, poses, commands as ROS 2 MCAP.")
        ] = None,
        tracker: Annotated[
            bool, typer.Option(help="Smooth poses; reject ID glitches and pose flips.")
        ] = False,
        calibrate: Annotated[
            bool,
            typer.Option(
                help="Give the behaviour the camera model markerservo calibrate estimates "
                "from chessboard views rendered through the camera, not the scene's."
            ),
        ] = False,
        ideal: Annotated[
            bool | None,
            typer.Option(
                "--ideal/--realistic",
                help="Sensing profile. Realistic (default for built-in scenes): calibration "
                "from rendered chessboard views, mount and marker-size errors, latency, blur, "
                "noise, JPEG, changing light, odometry errors (docs/sensing.md). Ideal "
                "(default for a scene file): the scene exactly as written.",
                show_default=False,
            ),
        ] = None,
        backend: Annotated[
            str,
            typer.Option(
                metavar="auto|opencv|apriltag3",
                help="Detection back end: opencv, apriltag3 (AprilTag families only) or "
                "auto (per family the one that measured best on real photos).",
            ),
        ] = "auto",
    ) -> None:
        try:
            from markerservo.markers import check_backend

            # bad input is one line before the progress bar, not under it (and before the
            # runner is imported: a rejected value costs milliseconds, not a quarter second)
            check_backend(backend)
            params = parse_params(param)
            check_params(behavior, params)
            from markerservo.runner import RunConfig

            cfg = RunConfig(
                behavior=behavior,
                scene=scene or DEFAULT_SCENES.get(behavior, "chase"),
                seed=seed,
                duration=duration,
                out_dir=out or Path("runs") / behavior,
                video=not no_video,
                realtime=realtime,
                params=dict(params),
                settle_s=None if full_duration else 2.0,
                tracker=tracker,
                calibrate=calibrate,
                profile=None if ideal is None else ("ideal" if ideal else "realistic"),
                backend=backend,
                view=view,
                record=record,
            )
            from markerservo.sim.scene import load_scene

            load_scene(cfg.scene)  # a bad scene too is one line before the progress bar
            m = run_and_report(cfg)
        except KeyboardInterrupt:  # before the run started, or once its directory was done
            _report_interrupt(out or Path("runs") / behavior)
        if json_out:
            typer.echo(json.dumps(m, indent=2))
        if not m.get("success"):
            raise typer.Exit(ExitCode.INTERRUPTED if m.get("interrupted") else ExitCode.NOT_REACHED)

    command.__doc__ = f"Run the {behavior!r} behaviour in the simulator and write a run directory."
    return _signals_held_until_running(command)


def _signals_held_until_running(command: Callable[..., None]) -> Callable[..., None]:
    """Ctrl-C, ``kill`` (SIGTERM) and a closed terminal (SIGHUP) all stop the robot and
    leave a complete run directory: held from the command's start (the entry point took
    them; taken again for ``main()`` called from code) until the runner's first step is
    done, then delivered between steps (``markerservo.signals``)."""

    @functools.wraps(command)  # typer reads the wrapped signature
    def held(*args: Any, **kwargs: Any) -> None:
        signals.install()
        with signals.held():
            command(*args, **kwargs)

    return held


def _report_interrupt(out: Path) -> NoReturn:
    """One line for a run interrupted before it started, or once its directory was done."""
    done = (out / "metrics.json").is_file()
    console.print(f"interrupted; run directory: {out}/" if done else
                  "interrupted before the run started: nothing written")  # fmt: skip
    raise typer.Exit(ExitCode.INTERRUPTED)


def register(sim_app: typer.Typer) -> None:
    """``sim search-and-stop | chase | pick-and-follow | overhead-nav``."""
    from markerservo.cli.params import params_epilog

    for name in DEFAULT_SCENES:
        sim_app.command(name, epilog=params_epilog(name))(_make_command(name))


def register_demo(root: typer.Typer) -> None:
    """The root ``demo``."""

    def demo(
        no_video: Annotated[bool, typer.Option("--no-video", help="Skip video.mp4.")] = False,
        seed: Annotated[int, typer.Option(min=0, help="Random seed.")] = 0,
        view: Annotated[
            bool, typer.Option("--view", help="Show the live feed (needs a display).")
        ] = False,
    ) -> None:
        """The main job: a simulated TurtleBot3 finds and chases a marker (runs/demo/)."""
        from markerservo.runner import RunConfig

        cfg = RunConfig("chase", "chase", seed=seed, duration=60.0, out_dir=DEMO_DIR,
                        video=not no_video, view=view)  # fmt: skip
        m = run_and_report(cfg)
        if not m.get("success"):
            raise typer.Exit(ExitCode.INTERRUPTED if m.get("interrupted") else ExitCode.NOT_REACHED)

    root.command("demo")(_signals_held_until_running(demo))
