"""``markerservo markers ...``: printable markers and boards."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

from markerservo.boards import DEFAULT_CHARUCO_DICTIONARY, make_board, write_board_pdf
from markerservo.errors import MarkerServoError
from markerservo.markers import DEFAULT_DICTIONARY, parse_ids
from markerservo.sheets import A4_MM, SheetSpec, write_pdf, write_pngs

app = typer.Typer(
    help="Printable marker sheets and calibration boards (PDF at true scale, or PNGs).",
    no_args_is_help=True,
)

err = Console(stderr=True, highlight=False, soft_wrap=True)

PAGES_MM = {"a4": A4_MM, "letter": (215.9, 279.4), "a3": (297.0, 420.0)}


@app.command("generate", no_args_is_help=True)
def generate(
    out: str = typer.Option(
        ..., "--out", "-o", help="sheet.pdf (true-scale PDF) or a folder DIR/ (one PNG per id)."
    ),
    dictionary: str = typer.Option(DEFAULT_DICTIONARY, "--dict", "-d", help="e.g. 5X5_250."),
    ids: str = typer.Option("0-9", "--ids", help="Ids to print, e.g. '0-9,74'."),
    size_mm: float = typer.Option(
        100.0, "--size-mm", help="Edge of the black square in mm (what --marker-size measures)."
    ),
    quiet: int = typer.Option(1, "--quiet-modules", min=1, max=50, help="White margin, in modules."),
    page: str = typer.Option("a4", "--page", help="Paper for the PDF: a4, letter or a3."),
    dpi: float = typer.Option(300.0, "--dpi", min=50.0, help="Minimum print resolution of PNGs."),
) -> None:
    """Write markers at true physical size: a PDF sheet, or PNGs carrying their DPI."""
    paper = PAGES_MM.get(page.lower())
    if paper is None:
        raise MarkerServoError(f"unknown page size {page!r}; use one of {', '.join(PAGES_MM)}")
    spec = SheetSpec(dictionary, parse_ids(ids), size_mm, quiet_modules=quiet, page_mm=paper)
    p = Path(out)
    if p.suffix.lower() == ".pdf":
        pages = write_pdf(spec, p)
        err.print(f"wrote {p}: {len(spec.ids)} marker(s) on {pages} page(s), {size_mm:g} mm")
        return
    if p.suffix and not p.is_dir() and not out.endswith(("/", "\\")):
        raise MarkerServoError(
            f"--out {out}: give a .pdf file, or a folder (ending in /) for one PNG per marker"
        )
    paths = write_pngs(spec, p, min_dpi=dpi)
    err.print(f"wrote {len(paths)} PNG(s) to {p}/, each printing at {size_mm:g} mm")


@app.command("board", no_args_is_help=True)
def board(
    out: str = typer.Option(..., "--out", "-o", help="board.pdf (vector PDF at true scale)."),
    kind: str = typer.Option("chessboard", "--kind", "-k", help="chessboard or charuco."),
    corners: str | None = typer.Option(
        None, "--corners", help="Inner corners WxH, e.g. 8x6 (chessboards; ROS --size)."
    ),
    squares: str | None = typer.Option(None, "--squares", help="Squares WxH, e.g. 7x5."),
    square_mm: float = typer.Option(..., "--square-mm", help="Square edge in mm."),
    marker_mm: float | None = typer.Option(
        None, "--marker-mm", help="ChArUco marker edge in mm (e.g. 0.75 x the square)."
    ),
    dictionary: str = typer.Option(
        DEFAULT_CHARUCO_DICTIONARY, "--dict", "-d", help="ChArUco marker dictionary."
    ),
    page: str = typer.Option("auto", "--page", help="auto (A4, else A3), a4, a3 or letter."),
) -> None:
    """Write a printable chessboard or ChArUco calibration board (PDF at true scale)."""
    marker = None if marker_mm is None else marker_mm / 1000.0
    spec = make_board(kind, square_mm / 1000.0, corners, squares, marker, dictionary)
    lay = write_board_pdf(spec, out, page)
    pw, ph = lay.page_mm
    err.print(f"wrote {out}: {spec.describe()} on {lay.page.upper()} ({pw:g} x {ph:g} mm)")
