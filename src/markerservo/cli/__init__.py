"""The ``markerservo`` command. Each sub-command lives in its own module, imported only when
that command runs (or shows its help): ``markerservo --help`` and a command's start-up pay
for typer and what the command itself uses, never for OpenCV, matplotlib or rclpy of the
others (issue 16: the eager imports cost 1.2 s of CPU before any command ran).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Iterator, MutableMapping
from dataclasses import dataclass
from typing import Any

import typer
from typer.core import TyperGroup

from markerservo import signals
from markerservo.errors import MarkerServoError
from markerservo.quiet import quiet_libraries


@dataclass(frozen=True)
class _Entry:
    """Where a root command lives: ``module.attr`` is either a ``typer.Typer`` (a group,
    added under the command's name) or ``register(app)`` adding the command to ``app``.
    ``help`` is what ``markerservo --help`` lists without importing the module; a test
    keeps it equal to the command's own first paragraph."""

    module: str
    attr: str
    help: str


_COMMANDS: dict[str, _Entry] = {
    "demo": _Entry("markerservo.cli.simrun", "register_demo",
                   "The main job: a simulated TurtleBot3 finds and chases a marker (runs/demo/)."),
    "sim": _Entry("markerservo.cli.sim", "app",
                  "Run behaviours in the embedded simulator; render scenes."),
    "detect": _Entry("markerservo.cli.detect", "register",
                     "Find markers (and, with --camera and --marker-size, their poses) in "
                     "images, video or ROS bags (e.g. markerservo detect run.bag --topic "
                     "/camera/image_raw)."),
    "calibrate": _Entry("markerservo.cli.calibrate", "register",
                        "Calibrate a camera from views of a chessboard or ChArUco board; "
                        "write ost.yaml."),
    "camera": _Entry("markerservo.cli.camera", "app", "Camera calibration files: show, convert."),
    "markers": _Entry("markerservo.cli.markers", "app",
                      "Printable marker sheets and calibration boards (PDF at true scale, or "
                      "PNGs)."),
    "plan": _Entry("markerservo.cli.plan", "register",
                   "Map one overhead image and plan an A* path from the robot to the target."),
    "params": _Entry("markerservo.cli.params", "register",
                     "List a behaviour's parameters (-p NAME=VALUE of sim, behavior_params.NAME "
                     "of ros servo) with default, unit, type and meaning."),
    "scenes": _Entry("markerservo.cli.scenes", "register",
                     "List the built-in simulator scenes (where they live, and each one's "
                     "description), or copy one to edit."),
    "report": _Entry("markerservo.cli.report", "register",
                     "Redraw a run's figures from its timeseries.csv (and plots.json), as PNG, "
                     "PDF or SVG: the same figures the run wrote, e.g. after editing the CSV."),
    "sweep": _Entry("markerservo.cli.sweep", "register",
                    "Run a behaviour many times in the simulator over seeds, scenes and "
                    "parameter values, in parallel; one table of the runs, a summary and "
                    "plots."),
    "bench": _Entry("markerservo.cli.bench", "register",
                    "Benchmark suites; running some updates their keys in results.json, keeps "
                    "the rest."),
    "ros": _Entry("markerservo.cli.ros", "app",
                  "ROS 2 nodes: detector, servo, sim (needs the 'ros' extra)."),
    "ros1": _Entry("markerservo.cli.ros1", "app",
                   "ROS 1 (Noetic) nodes over rospy: detector, servo, sim (Debian's ROS 1 "
                   "packages)."),
}  # fmt: skip


def load_command(name: str) -> Any:
    """The click command of a root command, its module imported now."""
    entry = _COMMANDS[name]
    target = getattr(importlib.import_module(entry.module), entry.attr)
    holder = typer.Typer(add_completion=False)
    if isinstance(target, typer.Typer):
        holder.add_typer(target, name=name)
    else:
        target(holder)
    command = typer.main.get_group(holder).commands[name]
    command.short_help = entry.help  # one line in every listing, wrapped by the terminal
    return command


class _Commands(MutableMapping[str, Any]):
    """The root group's commands: names from the table, each loaded on first use. While the
    root's help is drawn, a command is a stand-in with the table's help, so the listing
    imports nothing."""

    def __init__(self) -> None:
        self.loaded: dict[str, Any] = {}
        self.listing = False

    def __getitem__(self, name: str) -> Any:
        if name not in _COMMANDS:
            raise KeyError(name)
        if self.listing and name not in self.loaded:
            import click

            return click.Command(name, short_help=_COMMANDS[name].help)
        if name not in self.loaded:
            self.loaded[name] = load_command(name)
        return self.loaded[name]

    def __setitem__(self, name: str, command: Any) -> None:
        raise TypeError(f"markerservo's commands come from its table; cannot add {name!r}")

    def __delitem__(self, name: str) -> None:
        raise TypeError(f"cannot remove the command {name!r}")

    def __iter__(self) -> Iterator[str]:
        return iter(_COMMANDS)

    def __len__(self) -> int:
        return len(_COMMANDS)


class _LazyGroup(TyperGroup):
    def __init__(self, **attrs: Any) -> None:
        super().__init__(**attrs)
        self.commands = self.lazy = _Commands()

    def format_help(self, ctx: Any, formatter: Any) -> None:
        self.lazy.listing = True
        try:
            super().format_help(ctx, formatter)
        finally:
            self.lazy.listing = False


app = typer.Typer(
    name="markerservo",
    help="Marker-based visual servoing: cameras, markers, pose, behaviours, simulator.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    cls=_LazyGroup,
)


# Their runs release the signals the entry point holds once the first step is done.
_HOLD_SIGNALS = {"sim", "demo"}


@app.callback()
def _root(ctx: typer.Context) -> None:
    """Marker-based visual servoing: cameras, markers, pose, behaviours, simulator."""
    if ctx.invoked_subcommand not in _HOLD_SIGNALS:
        signals.release()  # a Ctrl-C held since start-up ends the command now


def _error(message: str) -> None:
    from rich.console import Console
    from rich.markup import escape

    from markerservo.cli.terminal import printable

    # escape: messages quote user text such as "[width, height]", which is not markup;
    # printable: nor may the text from a file drive the terminal
    Console(stderr=True, highlight=False, soft_wrap=True).print(
        f"[bold red]error:[/] {escape(printable(message))}", markup=True
    )


def main(argv: list[str] | None = None) -> int:
    """Entry point: a user error (or an I/O error of the machine) prints one line and
    exits 1; a usage error exits 2; Ctrl-C exits 130 (``cli.exits.ExitCode``)."""
    quiet_libraries()  # our one-line messages say what OpenCV and FFmpeg would print
    try:
        app(args=argv)  # standalone: exits through SystemExit with the command's code
    except SystemExit as exc:  # returned, so main() is callable as a function too
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except MarkerServoError as exc:
        _error(str(exc))
        return 1
    except OSError as exc:  # the machine, not the input: a full disk, a read-only folder
        where = f"{exc.filename}: " if exc.filename else ""
        _error(f"{where}{exc.strerror or exc}; check the space and permissions there")
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
