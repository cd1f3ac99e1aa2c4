"""``markerservo ros1 ...``: the ROS 1 (Noetic) nodes over rospy, Debian's ROS 1 packages.

The same nodes as ``markerservo ros`` (ROS 2), with ROS 1's arguments: every extra
argument is ``NAME:=VALUE``, a private parameter (``_marker_size:=0.1``, the ROS 2
parameter names), a remapping (``cmd_vel:=/mobile_base/cmd_vel``) or ``__ns:=/robot1``;
rospy reads them. rospy and the node modules are imported only inside the commands, so
``markerservo --help`` does not load ROS.
"""

from __future__ import annotations

from pathlib import Path

import typer

app = typer.Typer(
    help="ROS 1 (Noetic) nodes over rospy: detector, servo, sim (Debian's ROS 1 packages).",
    no_args_is_help=True,
)

# Extra arguments are ROS 1's NAME:=VALUE (checked by markerservo.ros1.params.check_args).
ROS_CONTEXT = {"allow_extra_args": True, "ignore_unknown_options": True}

PARAMS_HELP = (
    "YAML mapping of the node's private parameters (as rosparam load takes it); "
    "_name:=value and the parameter server win over it"
)


def _params(path: Path | None) -> str | None:
    return None if path is None else str(path)


@app.command("servo", context_settings=ROS_CONTEXT)
def servo(
    ctx: typer.Context,
    behavior: str = typer.Argument(
        ..., help="behaviour: chase | search-and-stop | pick-and-follow | overhead-nav"
    ),
    params_file: Path | None = typer.Option(None, "--params-file", help=PARAMS_HELP),
) -> None:
    """Run a behaviour on a ROS 1 image stream; publish cmd_vel (Twist or TwistStamped).

    Zero velocity when images stop (_image_timeout:=0.5), the target is lost too long, or
    the node is stopped (SIGINT/SIGTERM). Parameters are the ROS 2 servo's plus
    _estimated_pose_topic (seed 002's /estimated_pose): markerservo ros1 params servo. Example: markerservo ros1 servo overhead-nav
    _extrinsics_file:=arena/overhead_extrinsics.yaml _estimated_pose_topic:=/estimated_pose
    """
    from markerservo.ros1._rospy import require_rospy

    require_rospy()
    from markerservo.ros1.servo_node import run

    raise typer.Exit(run(list(ctx.args), _params(params_file), behavior))


@app.command("sim", context_settings=ROS_CONTEXT)
def sim(
    ctx: typer.Context,
    params_file: Path | None = typer.Option(None, "--params-file", help=PARAMS_HELP),
) -> None:
    """The simulator as a ROS 1 node: camera, CameraInfo, odom, sim/truth out; cmd_vel in.

    Example: markerservo ros1 sim _scene:=overhead_arena (markerservo scenes lists them).
    """
    from markerservo.ros1._rospy import require_rospy

    require_rospy()
    from markerservo.ros1.sim_bridge import run

    raise typer.Exit(run(list(ctx.args), _params(params_file)))


@app.command("detector", context_settings=ROS_CONTEXT)
def detector(
    ctx: typer.Context,
    params_file: Path | None = typer.Option(None, "--params-file", help=PARAMS_HELP),
) -> None:
    """Detect markers on a ROS 1 image topic; publish their poses (and JSON detections).

    Topics: markers/poses, markers/pose_<id>, markers/detections. Example: markerservo ros1 detector _marker_size:=0.15 camera/image_raw:=/usb_cam/image_raw
    """
    from markerservo.ros1._rospy import require_rospy

    require_rospy()
    from markerservo.ros1.detector_node import run

    raise typer.Exit(run(list(ctx.args), _params(params_file)))


@app.command("params")
def params(
    node: str = typer.Argument(..., help="servo | sim | detector"),
) -> None:
    """List a node's private parameters (_name:=value) with type, default and meaning.

    The servo's behaviour parameters are ~behavior_params/<name>: markerservo params
    BEHAVIOUR lists them. Example: markerservo ros1 params servo
    """
    from markerservo.errors import MarkerServoError
    from markerservo.ros.params import help_table
    from markerservo.ros1 import config

    if node == "servo":
        from markerservo.ros.servo_core import ServoConfig

        classes: list[type] = [ServoConfig, config.Ros1Options]
    elif node == "detector":
        from markerservo.ros.detector_core import DetectorConfig

        classes = [DetectorConfig]
    elif node == "sim":
        classes = [config.SimConfig]
    else:
        raise MarkerServoError(f"unknown node {node!r}; choose servo, sim or detector")
    rows = [r for cls in classes for r in help_table(cls)]
    w = [max(len(r[i]) for r in rows) for i in range(3)]
    for name, tp, default, text in rows:
        note = " (ROS 2 only: no effect under ROS 1)" if name in config.ROS2_ONLY else ""
        typer.echo(f"_{name:<{w[0]}}  {tp:<{w[1]}}  {default:<{w[2]}}  {text}{note}")


@app.command("setup")
def setup() -> None:
    """Link Debian's ROS 1 Python packages (only those) for this venv; ./run does it.

    Example: markerservo ros1 setup
    """
    from markerservo.ros1._rospy import setup as link

    typer.echo(f"ROS 1 packages linked in {link()}")


def _standalone() -> int:
    """``python -m markerservo.cli.ros1 ...``: the commands without the root CLI."""
    import sys

    from markerservo.errors import MarkerServoError

    try:
        app()
    except MarkerServoError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(_standalone())
