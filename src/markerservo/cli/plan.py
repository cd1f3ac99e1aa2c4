"""``markerservo plan``: map and plan on one overhead image (seed 002)."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the ``plan`` command to the root app."""
