"""What every node's ``python -m`` entry shares: ``--help`` text and one-line user errors."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any

from markerservo.errors import MarkerServoError
from markerservo.ros import params


def usage_text(config: type[Any], node_name: str, usage: str, extra: Sequence[str] = ()) -> str:
    """``--help``: how to run the node and every parameter with its type and default."""
    rows = params.help_table(config)
    width = max(len(r[0]) for r in rows)
    dwidth = max(len(r[2]) for r in rows)
    lines = [
        f"usage: {usage}",
        "",
        *extra,
        f"ROS 2 node {node_name}; parameters (-p name:=value or a params YAML under",
        f"'/**/{node_name}: ros__parameters:'):",
    ]
    lines += [f"  {n:<{width}}  {t:<8} {d:<{dwidth}} {h}" for n, t, d, h in rows]
    return "\n".join(lines)


def split_help(argv: Sequence[str] | None) -> tuple[list[str], list[str], bool]:
    """(all args, the part before ``--ros-args``, whether help was asked for)."""
    args = list(sys.argv[1:] if argv is None else argv)
    head = args[: args.index("--ros-args")] if "--ros-args" in args else args
    return args, head, ("-h" in head or "--help" in head)


def run_main(run: Callable[[], int]) -> int:
    """Run a node; a MarkerServoError is one line on stderr and exit 1."""
    try:
        return run()
    except MarkerServoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


def spin_node(node_name: str, args: Sequence[str], factory: Callable[[], Any]) -> int:
    """``rclpy.init``, spin the node until Ctrl-C or an external shutdown, clean up."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=[node_name, *args])
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
