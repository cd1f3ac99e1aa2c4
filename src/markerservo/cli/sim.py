"""``markerservo sim ...`` and ``markerservo demo``: behaviours in the embedded simulator."""

from __future__ import annotations

import typer

app = typer.Typer(
    help="Run behaviours in the embedded simulator; render scenes.", no_args_is_help=True
)


def register(root: typer.Typer) -> None:
    """Add ``demo`` to the root app."""
