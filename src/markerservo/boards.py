"""Calibration boards: chessboard and ChArUco definitions, textures and true-scale PDFs.

Board frame (OpenCV's ChArUco convention, used for chessboards too): origin at the board's
top-left outer corner, x to the right, y down the printed page, z into the board. A
chessboard of ``squares`` (cols, rows) has (cols-1) x (rows-1) inner corners; inner corner
(i, j) sits at ((i+1) s, (j+1) s, 0), listed row by row as ``cv2.findChessboardCorners``
returns them. Square (0, 0) is black on both kinds of board.

The PDF is drawn like ``markerservo.sheets``: matplotlib axes in millimetres that fill the
page exactly, every black area one filled vector path (no seams), a label with the spec
and a 50 mm ruler to check that the printer kept the scale.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.errors import MarkerServoError
from markerservo.markers import canonical_dictionary_name, dictionary_size, get_dictionary
from markerservo.sheets import A4_MM, MM_PER_INCH, marker_path

if TYPE_CHECKING:  # matplotlib only for the PDF: a calibration view needs no figure
    from matplotlib.figure import Figure
    from matplotlib.path import Path as MplPath

BoardKind = Literal["chessboard", "charuco"]
A3_MM = (297.0, 420.0)
PAGES_MM: dict[str, tuple[float, float]] = {
    "a4": A4_MM,
    "letter": (215.9, 279.4),
    "a3": A3_MM,
}
AUTO_PAGES = ("a4", "a3")  # tried in this order, each portrait then landscape
DEFAULT_CHARUCO_DICTIONARY = "DICT_5X5_100"


def parse_pair(text: str, what: str) -> tuple[int, int]:
    """'8x6' -> (8, 6) (also '8X6', '8,6')."""
    parts = text.lower().replace(",", "x").replace("*", "x").split("x")
    try:
        a, b = (int(p) for p in parts)
    except ValueError as exc:
        raise MarkerServoError(f"cannot read {what} {text!r}; write it as WxH, e.g. 8x6") from exc
    if a < 1 or b < 1:
        raise MarkerServoError(f"{what} {text!r}: both numbers must be positive")
    return a, b


def make_board(
    kind: str,
    square: float,
    corners: str | None = None,
    squares: str | None = None,
    marker: float | None = None,
    dictionary: str | None = None,
) -> BoardSpec:
    """The board as a user describes it: inner corners ('8x6', ROS --size) OR squares."""
    if (corners is None) == (squares is None):
        raise MarkerServoError(
            "give the board's size once: --corners WxH (inner corners, as ROS --size) "
            "or --squares WxH (squares)"
        )
    if corners is not None:
        w, h = parse_pair(corners, "--corners")
        cols, rows = w + 1, h + 1
    else:
        cols, rows = parse_pair(squares or "", "--squares")
    k = kind.lower()
    if k == "chessboard":
        if marker is not None:
            raise MarkerServoError("a marker size is only for ChArUco boards")
        return BoardSpec("chessboard", (cols, rows), square)
    if k == "charuco":
        return BoardSpec("charuco", (cols, rows), square, marker, dictionary)
    raise MarkerServoError(f"unknown board kind {kind!r}; use chessboard or charuco")


@dataclass(frozen=True)
class BoardSpec:
    """A calibration board. Lengths in metres.

    ``squares``: (cols, rows) of squares. For a chessboard people usually give the inner
    corners instead: ``BoardSpec.chessboard((8, 6), 0.08)`` (seed 002's ``--size 8x6
    --square 0.08``) is 9 x 7 squares. ChArUco boards also need the marker edge and the
    dictionary; ``legacy`` selects OpenCV's pre-4.6 layout (other generators' boards with
    an even number of rows).
    """

    kind: BoardKind
    squares: tuple[int, int]
    square: float
    marker: float | None = None
    dictionary: str | None = None
    legacy: bool = False

    def __post_init__(self) -> None:
        if self.kind not in ("chessboard", "charuco"):
            raise MarkerServoError(f"unknown board kind {self.kind!r}; use chessboard or charuco")
        cols, rows = (int(v) for v in self.squares)
        object.__setattr__(self, "squares", (cols, rows))
        if not (math.isfinite(self.square) and self.square > 0):
            raise MarkerServoError(f"square size must be a positive length, got {self.square}")
        if self.kind == "chessboard":
            if cols < 3 or rows < 3:
                raise MarkerServoError(
                    f"a chessboard needs at least 2x2 inner corners, got {cols - 1}x{rows - 1}"
                )
            return
        if cols < 2 or rows < 2 or cols * rows < 5:
            raise MarkerServoError(f"a ChArUco board needs at least 2x3 squares, got {cols}x{rows}")
        if self.marker is None:
            raise MarkerServoError(
                "a ChArUco board needs its marker size (the marker edge, e.g. 0.75 x the square)"
            )
        if not (math.isfinite(self.marker) and 0 < self.marker < self.square):
            raise MarkerServoError(
                f"ChArUco marker size {self.marker:g} must be positive and smaller than the "
                f"square {self.square:g}"
            )
        name = canonical_dictionary_name(self.dictionary or DEFAULT_CHARUCO_DICTIONARY)
        object.__setattr__(self, "dictionary", name)
        needed = (cols * rows) // 2
        if dictionary_size(name) < needed:
            raise MarkerServoError(
                f"a {cols}x{rows} ChArUco board has {needed} markers but {name} has only "
                f"{dictionary_size(name)}; pick a bigger dictionary"
            )

    # --- construction -------------------------------------------------------------
    @classmethod
    def chessboard(cls, inner_corners: tuple[int, int], square: float) -> BoardSpec:
        w, h = inner_corners
        return cls("chessboard", (int(w) + 1, int(h) + 1), square)

    @classmethod
    def charuco(
        cls,
        squares: tuple[int, int],
        square: float,
        marker: float,
        dictionary: str = DEFAULT_CHARUCO_DICTIONARY,
        legacy: bool = False,
    ) -> BoardSpec:
        return cls("charuco", squares, square, marker, dictionary, legacy)

    # --- geometry -----------------------------------------------------------------
    @property
    def inner_corners(self) -> tuple[int, int]:
        return self.squares[0] - 1, self.squares[1] - 1

    @property
    def size_m(self) -> tuple[float, float]:
        """(width, height) of the squared area in metres."""
        return self.squares[0] * self.square, self.squares[1] * self.square

    @property
    def corner_count(self) -> int:
        w, h = self.inner_corners
        return w * h

    def object_points(self) -> NDArray[np.float64]:
        """All inner corners in the board frame (Nx3), in detection / ChArUco-id order."""
        w, h = self.inner_corners
        i, j = np.meshgrid(np.arange(w), np.arange(h))
        pts = np.column_stack([(i.ravel() + 1) * self.square, (j.ravel() + 1) * self.square])
        return np.column_stack([pts, np.zeros(w * h)])

    @cached_property
    def cv_board(self) -> cv2.aruco.CharucoBoard:
        """The OpenCV ChArUco board (ChArUco only)."""
        if self.kind != "charuco" or self.marker is None or self.dictionary is None:
            raise MarkerServoError("only a ChArUco board has an OpenCV CharucoBoard")
        b = cv2.aruco.CharucoBoard(
            self.squares, self.square, self.marker, get_dictionary(self.dictionary)
        )
        b.setLegacyPattern(self.legacy)
        return b

    def black_squares(self) -> list[tuple[int, int]]:
        """(col, row) of every black square."""
        cols, rows = self.squares
        if self.kind == "chessboard":
            return [(c, r) for r in range(rows) for c in range(cols) if (r + c) % 2 == 0]
        white = {c_r for c_r, _ in self.marker_squares()}
        return [(c, r) for r in range(rows) for c in range(cols) if (c, r) not in white]

    def marker_squares(self) -> list[tuple[tuple[int, int], int]]:
        """((col, row), id) of every ChArUco marker (markers sit in the white squares)."""
        if self.kind != "charuco":
            return []
        b = self.cv_board
        out = []
        for corners, marker_id in zip(
            b.getObjPoints(), np.asarray(b.getIds()).ravel(), strict=True
        ):
            ctr = np.asarray(corners, dtype=np.float64).reshape(-1, 3)[:, :2].mean(axis=0)
            c, r = (int(v) for v in np.floor(ctr / self.square))
            out.append(((c, r), int(marker_id)))
        return out

    def describe(self) -> str:
        """One line for labels and reports, in mm."""
        cols, rows = self.squares
        sq = f"{self.square * 1000:g} mm squares"
        if self.kind == "chessboard":
            w, h = self.inner_corners
            return f"chessboard {w}x{h} inner corners ({cols}x{rows} squares), {sq}"
        assert self.marker is not None
        legacy = ", legacy layout" if self.legacy else ""
        return (
            f"ChArUco {cols}x{rows} squares, {sq}, {self.marker * 1000:g} mm markers, "
            f"{self.dictionary}{legacy}"
        )


# --- textures (simulation, screens) ---------------------------------------------------
def board_image(
    spec: BoardSpec, px_per_square: int = 64, margin_squares: float = 1.0
) -> NDArray[np.uint8]:
    """Gray bitmap of the board with a white margin of ``margin_squares`` squares.

    The squared area starts at pixel ``round(margin_squares * px_per_square)``; each
    square is exactly ``px_per_square`` pixels, so the bitmap is geometrically exact.
    """
    if px_per_square < 4:
        raise MarkerServoError("px_per_square must be at least 4")
    cols, rows = spec.squares
    img: NDArray[np.uint8]
    if spec.kind == "chessboard":
        img = np.full((rows * px_per_square, cols * px_per_square), 255, np.uint8)
        for c, r in spec.black_squares():
            img[r * px_per_square : (r + 1) * px_per_square,
                c * px_per_square : (c + 1) * px_per_square] = 0  # fmt: skip
    else:
        img = np.asarray(
            spec.cv_board.generateImage(
                (cols * px_per_square, rows * px_per_square), marginSize=0, borderBits=1
            ),
            dtype=np.uint8,
        )
    m = round(margin_squares * px_per_square)
    return np.asarray(cv2.copyMakeBorder(img, m, m, m, m, cv2.BORDER_CONSTANT, value=255))


# --- printable PDF --------------------------------------------------------------------
@dataclass(frozen=True)
class BoardLayout:
    """Where the board goes: page name and size (mm, portrait or landscape) and the
    lower-left corner of the squared area from the page's lower-left corner (y up)."""

    page: str
    page_mm: tuple[float, float]
    x_mm: float
    y_mm: float


MARGIN_MM = 10.0  # white around the board: printers' unprintable edge + the detector's quiet zone
LABEL_MM = 12.0  # band under the board for the label and the ruler


def plan_board(spec: BoardSpec, page: str = "auto") -> BoardLayout:
    """The first page (A4, then A3; portrait, then landscape) the board fits on, centred."""
    w_mm, h_mm = (v * 1000.0 for v in spec.size_m)
    key = page.lower()
    if key != "auto" and key not in PAGES_MM:
        raise MarkerServoError(f"unknown page size {page!r}; use auto, {', '.join(PAGES_MM)}")
    names = AUTO_PAGES if key == "auto" else (key,)
    for name in names:
        pw, ph = PAGES_MM[name]
        for size in ((pw, ph), (ph, pw)):
            if w_mm + 2 * MARGIN_MM <= size[0] and h_mm + 2 * MARGIN_MM + LABEL_MM <= size[1]:
                x = (size[0] - w_mm) / 2.0
                y = MARGIN_MM + LABEL_MM + (size[1] - 2 * MARGIN_MM - LABEL_MM - h_mm) / 2.0
                return BoardLayout(name, size, x, y)
    pw, ph = PAGES_MM[names[-1]]
    raise MarkerServoError(
        f"the board ({w_mm:g} x {h_mm:g} mm) does not fit on {names[-1].upper()} "
        f"({pw:g} x {ph:g} mm, {MARGIN_MM:g} mm margins and a {LABEL_MM:g} mm label band); "
        "use fewer or smaller squares"
    )


def _squares_path(spec: BoardSpec, x0: float, y0: float) -> MplPath:
    from matplotlib.path import Path as MplPath

    """All black squares as one compound path (mm, y up; row 0 at the top)."""
    s = spec.square * 1000.0
    top = y0 + spec.squares[1] * s
    verts: list[tuple[float, float]] = []
    codes: list[np.uint8] = []
    for c, r in spec.black_squares():
        x1, y2 = x0 + c * s, top - r * s
        x2, y1 = x1 + s, y2 - s
        verts += [(x1, y1), (x2, y1), (x2, y2), (x1, y2), (x1, y1)]
        codes += [MplPath.MOVETO, MplPath.LINETO, MplPath.LINETO, MplPath.LINETO,
                  MplPath.CLOSEPOLY]  # fmt: skip
    return MplPath(np.asarray(verts), np.asarray(codes, dtype=np.uint8))


def board_figure(spec: BoardSpec, page: str = "auto") -> tuple[Figure, BoardLayout]:
    """The board on one page at true scale, with its label and a 50 mm ruler."""
    from matplotlib.patches import PathPatch

    lay = plan_board(spec, page)
    pw, ph = lay.page_mm
    from matplotlib.figure import Figure

    fig = Figure(figsize=(pw / MM_PER_INCH, ph / MM_PER_INCH))
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))  # data units = mm on the paper
    ax.set_xlim(0, pw)
    ax.set_ylim(0, ph)
    ax.set_axis_off()
    ax.add_patch(
        PathPatch(_squares_path(spec, lay.x_mm, lay.y_mm), facecolor="black", edgecolor="none",
                  lw=0, gid="squares")
    )  # fmt: skip
    s = spec.square * 1000.0
    if spec.kind == "charuco":
        assert spec.marker is not None and spec.dictionary is not None
        m = spec.marker * 1000.0
        top = lay.y_mm + spec.squares[1] * s
        for (c, r), marker_id in spec.marker_squares():
            mx = lay.x_mm + c * s + (s - m) / 2.0
            my = top - (r + 1) * s + (s - m) / 2.0
            path = marker_path(spec.dictionary, marker_id, mx, my, m)
            ax.add_patch(
                PathPatch(
                    path, facecolor="black", edgecolor="none", lw=0, gid=f"marker-{marker_id}"
                )
            )
    # Label, then the ruler under it, in the band under the board (two 6 pt lines ~5.3 mm).
    ty = lay.y_mm - 2.5
    label = (
        f"{spec.describe()}\nprint at 100 % / actual size, not 'fit to page'; "
        f"check the 50 mm ruler and measure a square"
    )
    ax.text(lay.x_mm, ty, label, fontsize=6, ha="left", va="top")
    rx, ry = lay.x_mm, lay.y_mm - LABEL_MM + 1.0
    ax.plot([rx, rx + 50.0], [ry, ry], color="black", lw=0.6)
    for t in (rx, rx + 50.0):
        ax.plot([t, t], [ry - 1.0, ry + 1.0], color="black", lw=0.6)
    ax.text(rx + 51.5, ry, "50 mm", fontsize=6, ha="left", va="center")
    return fig, lay


def write_board_pdf(spec: BoardSpec, path: str | Path, page: str = "auto") -> BoardLayout:
    """Write the board as a one-page vector PDF at true scale; returns where it went."""
    from matplotlib.backends.backend_pdf import PdfPages

    out = Path(path)
    if out.suffix.lower() != ".pdf":
        raise MarkerServoError(f"--out {out}: a board is written as a .pdf file")
    fig, lay = board_figure(spec, page)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        with PdfPages(out, metadata={"Title": spec.describe(), "Creator": "markerservo"}) as pdf:
            pdf.savefig(fig)
    except OSError as exc:
        raise MarkerServoError(f"cannot write {out}: {exc}") from exc
    return lay
