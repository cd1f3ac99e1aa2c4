"""``markerservo detect``: markers and poses from images, folders, videos, webcams."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the ``detect`` command to the root app."""
