"""The root command imports a sub-command's module only when that command runs (issue 16):
``markerservo --help`` lists every command from its table without OpenCV, NumPy,
matplotlib or rclpy, and the table stays equal to the commands themselves."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from markerservo.cli import _COMMANDS, load_command, main

HEAVY = ("numpy", "cv2", "matplotlib", "scipy", "rclpy", "av", "markerservo.behaviors.chase")


def _modules_after(code: str) -> set[str]:
    probe = f"import sys, json\n{code}\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True).stdout  # fmt: skip
    return set(json.loads(out.strip().splitlines()[-1]))


def test_root_help_imports_no_heavy_library() -> None:
    mods = _modules_after(
        "from markerservo.cli import main\nimport contextlib, io\n"
        "with contextlib.redirect_stdout(io.StringIO()): main(['--help'])"
    )
    assert "typer" in mods  # the probe did run the CLI
    assert not [m for m in HEAVY if m in mods]


def test_a_run_without_report_imports_no_plotting_video_or_ros() -> None:
    mods = _modules_after(
        "from markerservo.runner import RunConfig, run\n"
        "run(RunConfig('chase', 'chase', duration=0.5, out_dir=None))"
    )
    assert "cv2" in mods and "markerservo.behaviors.chase" in mods  # it ran
    for m in ("matplotlib", "av", "rclpy", "markerservo.behaviors.overhead_nav",
              "markerservo.planning", "markerservo.bench"):  # fmt: skip
        assert m not in mods, m


@pytest.mark.parametrize("name", list(_COMMANDS))
def test_the_table_says_what_each_command_says(name: str) -> None:
    command = load_command(name)
    assert command.name == name
    first = " ".join((command.help or "").split("\n\n")[0].split())
    assert _COMMANDS[name].help == first


def test_root_help_lists_every_command_once(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    listed = [ln.split()[1] for ln in capsys.readouterr().out.splitlines()
              if ln.startswith("│ ") and len(ln.split()) > 2 and ln.split()[1] in _COMMANDS]  # fmt: skip
    assert listed == list(_COMMANDS)


def test_a_mistyped_command_still_gets_a_suggestion(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simm"]) == 2
    err = capsys.readouterr().err
    assert "No such command" in err and "'sim'" in err


def test_a_sub_command_help_loads_only_its_module() -> None:
    mods = _modules_after(
        "from markerservo.cli import main\nimport contextlib, io\n"
        "with contextlib.redirect_stdout(io.StringIO()): main(['camera', '--help'])"
    )
    assert "markerservo.cli.camera" in mods
    assert "markerservo.cli.detect" not in mods and "matplotlib" not in mods
