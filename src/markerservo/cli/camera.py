"""``markerservo camera ...``: inspect and convert calibration files."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from markerservo.camera import CameraModel, principal_point_problem
from markerservo.camera_files import (
    FORMATS,
    SAVE_EXTENSIONS,
    format_for_path,
    fov_deg,
    read_camera,
    save_camera,
)
from markerservo.cli.terminal import printable
from markerservo.errors import CameraFileError, MarkerServoError

app = typer.Typer(help="Camera calibration files: show, convert.", no_args_is_help=True)
err_console = Console(stderr=True, highlight=False, soft_wrap=True)


def _g(x: float) -> str:
    return f"{x:.6g}" if math.isfinite(x) else str(x)


def _warn(message: str) -> None:
    err_console.print(f"[yellow]warning:[/] {escape(printable(message))}")


def _no_size(file: Path) -> str:
    return (
        f"{file} stores no image size: K is only right at the resolution it was calibrated "
        "at, which every image used with it must have"
    )


def _parse_size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d{1,7})\s*[xX]\s*(\d{1,7})\s*", text)
    if m is None or int(m[1]) == 0 or int(m[2]) == 0:
        raise MarkerServoError(f"--size {text!r:.40}: give WIDTHxHEIGHT in pixels, e.g. 1280x960")
    return int(m[1]), int(m[2])


def _sized(camera: CameraModel, src: Path, size: str | None) -> CameraModel:
    """The model with ``--size`` filled in; a size the file has already must agree."""
    if size is None:
        return camera
    width, height = _parse_size(size)
    if camera.width is not None and (camera.width, camera.height) != (width, height):
        raise MarkerServoError(
            f"{src} was calibrated at {camera.width}x{camera.height}, not {width}x{height}; "
            "--size only supplies a size the file does not store"
        )
    problem = principal_point_problem(camera.K, width, height)
    if problem is not None:
        raise CameraFileError(f"--size {width}x{height}: {problem}")
    return camera.with_size(width, height)


@app.command("show")
def show(
    file: Path = typer.Argument(..., help="Calibration file (ROS/OpenCV YAML, XML, .mat, JSON)."),
    as_json: bool = typer.Option(
        False, "--json", help="Print the JSON form (model, width, height, K, dist)."
    ),
) -> None:
    """Print a calibration file's camera model and the format it was read as."""
    camera, info = read_camera(file)
    if camera.width is None:
        _warn(_no_size(file))
    if as_json:
        # plain print: rich would wrap or colour the JSON
        print(json.dumps(camera.to_dict()))
        return
    # escape: file text is not rich markup; printable: nor terminal control sequences
    table = Table(title=escape(printable(str(file))), show_header=False, title_justify="left")
    table.add_column("field", style="bold")
    table.add_column("value")
    detail = info.description + (f" — {info.detail}" if info.detail else "")
    table.add_row("format", escape(printable(detail)))
    if camera.name:
        table.add_row("name", escape(printable(camera.name)))
    table.add_row("model", camera.model)
    size = (
        f"{camera.width}x{camera.height}"
        if camera.width is not None and camera.height is not None
        else "not stored"
    )
    table.add_row("size", size)
    for label, value in (
        ("fx", camera.fx),
        ("fy", camera.fy),
        ("cx", camera.cx),
        ("cy", camera.cy),
        ("skew", float(camera.K[0, 1])),
    ):
        table.add_row(label, _g(value))
    table.add_row("dist", escape("[" + ", ".join(_g(float(v)) for v in camera.dist) + "]"))
    fov = fov_deg(camera)
    if fov is not None:
        table.add_row("hfov", f"{fov[0]:.2f} deg")
        table.add_row("vfov", f"{fov[1]:.2f} deg")
    Console(highlight=False, soft_wrap=True).print(table)


@app.command("convert")
def convert(
    src: Path = typer.Argument(..., help="Calibration file to read (any supported format)."),
    dst: Path = typer.Argument(
        ..., help="File to write; the extension picks the format: " + ", ".join(SAVE_EXTENSIONS)
    ),
    force: bool = typer.Option(False, "--force", help="Replace DST if it exists."),
    size: str | None = typer.Option(
        None,
        "--size",
        metavar="WIDTHxHEIGHT",
        help="The image size the calibration was made at, for a file that does not store "
        "it (older MATLAB files); ROS camera_info (.yaml) needs one.",
    ),
) -> None:
    """Convert a calibration file; the output's extension chooses the format
    (.yaml ROS camera_info, .yml/.xml OpenCV FileStorage, .json, .mat MATLAB)."""
    fmt = format_for_path(dst)  # fail on a bad extension before reading anything
    if size is not None:
        _parse_size(size)  # a typo fails before anything is read
    if _same_file(src, dst):
        raise MarkerServoError(f"{dst}: input and output are the same file")
    if _exists(dst) and not force:
        raise MarkerServoError(f"{dst} exists; pass --force to replace it")
    camera, info = read_camera(src)
    camera = _sized(camera, src, size)
    if camera.width is None:
        # ROS needs the size (save_camera refuses: no bogus image_width: 0); the other
        # formats can say "unknown", so they are written without one, and the user told
        if fmt == "ros-yaml":
            raise CameraFileError(
                f"{src} stores no image size, which ROS camera_info needs; give the size "
                "it was calibrated at with --size WIDTHxHEIGHT (or convert to .yml, .xml, "
                ".json or .mat, which can leave it out)",
                src,
            )
        _warn(_no_size(src) + f"; {dst} is written without one (add it with --size)")
    save_camera(camera, dst, fmt)
    print(printable(f"wrote {dst} ({FORMATS[fmt]}) from {src} ({info.description})"))


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except (OSError, ValueError):  # a name too long to look up: save_camera says so
        return False


def _same_file(src: Path, dst: Path) -> bool:
    try:
        return dst.exists() and src.exists() and dst.resolve() == src.resolve()
    except (OSError, ValueError, RuntimeError):  # too long, a symlink loop: not the same
        return False
