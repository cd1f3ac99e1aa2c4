"""``markerservo sim ...`` and ``markerservo demo``: behaviours in the embedded simulator."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from markerservo import signals
from markerservo.cli.terminal import printable

if TYPE_CHECKING:
    from markerservo.sim.scene import WallSpec

MAX_RENDER_TIME = 3600.0  # s of simulated time (an hour): stepping there takes minutes

app = typer.Typer(
    help="Run behaviours in the embedded simulator; render scenes.", no_args_is_help=True
)


@app.command("render")
def render(
    scene: str = typer.Argument(..., help="Built-in scene name or path of a scene .yaml file."),
    out: Path = typer.Option(Path("sim_render"), "--out", "-o", help="Output directory."),
    seed: int = typer.Option(0, min=0, help="Random seed (noise, slip)."),
    at: float = typer.Option(
        0.0,
        "--time",
        min=0.0,
        max=MAX_RENDER_TIME,
        help="Simulated time (s) to render at; robots idle.",
    ),
    clean: bool = typer.Option(False, help="Leave out image effects (noise, blur, ...)."),
    ideal: bool | None = typer.Option(
        None,
        "--ideal/--realistic",
        show_default=False,
        help="Sensing profile (docs/sensing.md): realistic by default for a built-in scene "
        "(frames with its effects; the calibration and extrinsics as a user has them), ideal "
        "for a scene file.",
    ),
) -> None:
    """Write one frame per camera and a top view of SCENE, to check what a scene shows."""
    signals.release()  # nothing to keep whole here: a Ctrl-C ends it at once
    import cv2
    import numpy as np
    import yaml

    from markerservo.errors import MarkerServoError
    from markerservo.sim import World
    from markerservo.sim.scene import NAME_PATTERN
    from markerservo.sim.sensing import profile_for

    if math.isnan(at):
        raise typer.BadParameter("must be a number of seconds, not nan", param_hint="'--time'")
    asked = None if ideal is None else ("ideal" if ideal else "realistic")
    world = World.from_scene(scene, seed=seed, profile=profile_for(asked, scene))
    for name in world.cameras:  # each output is out/<camera>...: a plain name, never a path
        if not NAME_PATTERN.fullmatch(name):
            raise MarkerServoError(
                f"{scene}: camera name {name!r} is not a plain file name; nothing written"
            )
    while world.time + 1e-9 < at:
        world.step(None)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in world.cameras:
        img = world.render_camera(name, effects=not clean)
        path = out / f"{name}.png"
        if not cv2.imwrite(str(path), img):
            raise MarkerServoError(f"cannot write {path}")
        vis = [v.id for v in world.visible_markers(name)]
        written.append(f"{path}  (visible markers: {vis or 'none'})")
        # the camera's calibration beside its frame, as a user has it for a real camera
        # (realistic: estimated from chessboard views; the pose as measured, not the truth)
        cam = world.cameras[name]
        calib = out / f"{name}.yaml"
        world.belief.models[name].save(calib)
        written.append(f"{calib}  (ROS camera_info)")
        if cam.T_world_cam is not None:
            ext = out / f"{name}_extrinsics.yaml"
            T_believed = world.belief.poses[name]
            doc: dict[str, object] = {"T_world_cam": np.round(T_believed, 9).tolist()}
            arena = room_bounds(world.scene.walls)
            if arena is not None:  # markerservo plan keeps the robot inside these walls
                doc["arena_bounds"] = [round(v, 6) for v in arena]
            ext.write_text(
                "# pose of the camera's optical frame in the world (floor z = 0), metres;\n"
                "# arena_bounds: x0, y0, x1, y1 of the room's walls' inner faces (world, m)\n"
                + yaml.safe_dump(doc),
                encoding="utf-8",
            )
            written.append(f"{ext}  (extrinsics: T_world_cam)")
    top = out / "top.png"
    if not cv2.imwrite(str(top), world.top_view()):
        raise MarkerServoError(f"cannot write {top}")
    written.append(str(top))
    typer.echo(printable("\n".join(written)))


def room_bounds(walls: Sequence[WallSpec]) -> tuple[float, float, float, float] | None:
    """x0, y0, x1, y1 inside a scene's room walls (``room:``), None without a room."""
    room = [w for w in walls if w.boundary]
    if not room:
        return None
    xs = [v for w in room for v in (w.start[0], w.end[0])]
    ys = [v for w in room for v in (w.start[1], w.end[1])]
    t = max(w.thickness for w in room) / 2  # the walls are centred on the room's edge
    return min(xs) + t, min(ys) + t, max(xs) - t, max(ys) - t


def _add_behaviours() -> None:
    # the behaviour commands (``sim chase`` ...) live with ``demo`` in simrun
    from markerservo.cli.simrun import register

    register(app)


_add_behaviours()
