"""``markerservo plan``: map and plan on one overhead image (seed 002).

Writes ``OUT/map.png`` and ``OUT/waypoints.json`` and prints one summary line. Exit codes:
0 planned; 2 the image was read but no plan exists (the reason is printed and also stored
in ``waypoints.json``, so a script can tell "no path" from a bad input); 1 a bad input
(MarkerServoError, printed in one line by the root command).

The floor comes from extrinsics when the camera file (or ``--extrinsics``) holds a 4x4
``T_world_cam`` (floor = world z = 0) or ``T_cam_floor``; otherwise it is estimated from
the markers lying on the floor (the target marker lies on the floor).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
import yaml

from markerservo.errors import MarkerServoError


def _matrix(value: Any, key: str, path: Path) -> np.ndarray[Any, Any]:
    if isinstance(value, dict) and "data" in value:  # ROS/OpenCV style {rows, cols, data}
        value = value["data"]
    try:
        M = np.asarray(value, dtype=np.float64).reshape(4, 4)
    except (TypeError, ValueError) as exc:
        raise MarkerServoError(f"{path}: {key} must be a 4x4 matrix (16 numbers)") from exc
    return M


def read_extrinsics(path: Path) -> tuple[str, np.ndarray[Any, Any]] | None:
    """('T_world_cam' | 'T_cam_floor', 4x4) from a YAML/JSON file, or None if it has none."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None  # binary calibration files (.mat) carry no floor extrinsics here
    try:
        doc = yaml.safe_load(text.replace("%YAML:1.0", "", 1))
    except yaml.YAMLError:
        return None
    if not isinstance(doc, dict):
        return None
    for key in ("T_world_cam", "T_cam_floor"):
        for holder in (doc, doc.get("extrinsics")):
            if isinstance(holder, dict) and key in holder:
                return key, _matrix(holder[key], key, path)
    return None


def _parse_cell(text: str) -> tuple[int | None, float | None]:
    t = text.strip().lower()
    try:
        if t.endswith("px"):
            px = int(t[:-2])
            if px < 1:
                raise ValueError
            return px, None
        m = float(t.removesuffix("m"))
        if not m > 0:
            raise ValueError
        return None, m
    except ValueError as exc:
        raise MarkerServoError(
            f"cannot read cell size {text!r}; write metres (0.05) or pixels (40px)"
        ) from exc


def _floats(text: str, n: int, what: str, example: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != n or not all(np.isfinite(vals)):
        raise MarkerServoError(f"cannot read {what} {text!r}; write {n} numbers, e.g. {example}")
    return vals


def register(app: typer.Typer) -> None:
    """Add the ``plan`` command to the root app."""

    @app.command("plan")
    def plan_command(
        image: Annotated[Path, typer.Argument(help="Overhead image (real or rendered).")],
        camera: Annotated[Path, typer.Option("--camera", help="Calibration file of that image.")],
        robot_id: Annotated[int, typer.Option(help="Marker id on the robot.")] = 0,
        target_id: Annotated[int, typer.Option(help="Marker id of the target (on the floor).")] = 1,
        marker_size: Annotated[
            str, typer.Option(help="Marker edge (m), e.g. 0.15 or '0.15,0=0.1'.")
        ] = "0.15",
        dictionary: Annotated[str, typer.Option(help="Marker dictionary.")] = "DICT_5X5_250",
        cell: Annotated[
            str, typer.Option(help="Grid cell: metres (0.05, floor grid) or pixels (40px, seed).")
        ] = "40px",
        robot_radius: Annotated[float, typer.Option(help="Robot radius (m).")] = 0.105,
        margin: Annotated[float, typer.Option(help="Clearance beyond the radius (m).")] = 0.05,
        robot_marker_height: Annotated[
            float, typer.Option(help="Height of the robot's marker above the floor (m).")
        ] = 0.192,
        hsv: Annotated[
            str, typer.Option(help="Obstacle colour, e.g. 'h=170-10,s=100-255,v=60-255'.")
        ] = "",
        robot_marker_offset: Annotated[
            str, typer.Option(help="Marker centre in the robot's base frame 'x,y' (m).")
        ] = "0,0",
        bounds: Annotated[
            str,
            typer.Option(
                help="Arena on the floor 'x0,y0,x1,y1' (m, floor frame); default: all in view."
            ),
        ] = "",
        extrinsics: Annotated[
            Path | None, typer.Option(help="YAML/JSON with T_world_cam or T_cam_floor (4x4).")
        ] = None,
        out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("."),
    ) -> None:
        """Map one overhead image and plan an A* path from the robot to the target."""
        import cv2

        from markerservo.camera import CameraModel
        from markerservo.markers import Detector
        from markerservo.planning import GroundPlane, HSVThresholds, OverheadMapper, draw_map
        from markerservo.pose import MarkerSizes

        cam = CameraModel.load(camera)
        img = cv2.imread(str(image), cv2.IMREAD_COLOR)
        if img is None:
            raise MarkerServoError(f"cannot read image {image}; give a PNG/JPEG file")
        if cam.width is None or cam.height is None:
            cam = cam.with_size(img.shape[1], img.shape[0])
        ext = read_extrinsics(extrinsics) if extrinsics is not None else read_extrinsics(camera)
        if extrinsics is not None and ext is None:
            raise MarkerServoError(f"{extrinsics} holds no T_world_cam or T_cam_floor (4x4)")
        ground = None
        if ext is not None:
            key, M = ext
            ground = GroundPlane.from_T_world_cam(M) if key == "T_world_cam" else GroundPlane(M)
        cell_px, cell_m = _parse_cell(cell)
        ox, oy = _floats(robot_marker_offset, 2, "robot marker offset", "-0.032,0")
        box = _floats(bounds, 4, "bounds", "-1,-0.75,1,0.75") if bounds else None
        if box is not None and not (box[2] > box[0] and box[3] > box[1]):
            raise MarkerServoError(f"bounds {bounds!r} are empty; give x0 < x1 and y0 < y1")
        mapper = OverheadMapper(
            camera=cam,
            detector=Detector(dictionary),
            robot_id=robot_id,
            target_id=target_id,
            marker_sizes=MarkerSizes.parse(marker_size),
            hsv=HSVThresholds.parse(hsv) if hsv else HSVThresholds(),
            cell_px=cell_px if cell_px is not None else 40,
            cell_m=cell_m,
            robot_radius=robot_radius,
            margin=margin,
            robot_marker_height=robot_marker_height,
            robot_marker_offset=(ox, oy),
            ground=ground,
            bounds=None if box is None else (box[0], box[1], box[2], box[3]),
        )
        arena = mapper.build(img)
        result = mapper.plan(arena)
        out.mkdir(parents=True, exist_ok=True)
        doc = result.to_dict()
        doc["robot"] = arena.robot.to_dict() if arena.robot else None
        doc["target"] = arena.target.to_dict() if arena.target else None
        doc["ground"] = "extrinsics" if ground is not None else "floor markers"
        grid = arena.grid
        doc["grid"] = (
            None
            if grid is None
            else {
                "kind": grid.kind,
                "shape": list(grid.shape),
                "cell_px": grid.cell_px or None,
                "cell_m": round(grid.cell_m, 4),
                "inflation_m": grid.inflation_m,
            }
        )
        (out / "waypoints.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        if not cv2.imwrite(str(out / "map.png"), draw_map(arena, result)):
            raise MarkerServoError(f"cannot write {out / 'map.png'}")
        if not result.ok:
            typer.echo(
                f"FAILED: {result.reason} (wrote {out / 'map.png'}, {out / 'waypoints.json'})"
            )
            raise typer.Exit(2)
        typer.echo(
            f"planned {len(result.waypoints_ground)} way points, {result.length_m:.2f} m "
            f"(wrote {out / 'map.png'}, {out / 'waypoints.json'})"
        )
