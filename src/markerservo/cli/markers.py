"""``markerservo markers ...``: printable markers and boards."""

from __future__ import annotations

import typer

app = typer.Typer(
    help="Printable marker sheets (PDF at true scale, or PNGs).", no_args_is_help=True
)
