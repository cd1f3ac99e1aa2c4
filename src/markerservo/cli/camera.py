"""``markerservo camera ...``: inspect and convert calibration files."""

from __future__ import annotations

import typer

app = typer.Typer(help="Camera calibration files: show, convert.", no_args_is_help=True)
