"""``markerservo ros ...``: ROS 2 nodes (needs the ``ros`` extra)."""

from __future__ import annotations

import typer

app = typer.Typer(help="ROS 2 nodes: detector, servo, sim (needs the 'ros' extra).", no_args_is_help=True)
