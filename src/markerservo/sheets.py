"""Printable marker sheets: a PDF at true physical scale, or one PNG per marker.

The size of a marker is the edge of its black square (see docs/marker_size.png); around
it is a white quiet zone of ``quiet_modules`` modules (one module = one bit's width),
which the detector needs to find the black border. In the PDF each marker is one filled
vector path (crisp at any printer resolution, no seams between modules), labelled with
its id and dictionary, with cut marks just outside the corners of the quiet zone.

Layout is pure (``plan_sheet``); ``sheet_figures`` turns it into matplotlib figures and
``write_pdf`` / ``write_pngs`` do the I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from markerservo.errors import MarkerServoError
from markerservo.markers import canonical_dictionary_name, check_marker_id, marker_image

if TYPE_CHECKING:  # matplotlib is imported by what draws a page, not by who needs sizes
    from matplotlib.figure import Figure
    from matplotlib.path import Path as MplPath

MM_PER_INCH = 25.4
A4_MM = (210.0, 297.0)


@dataclass(frozen=True)
class SheetSpec:
    """What to print and on what paper. Lengths in millimetres."""

    dictionary: str
    ids: Sequence[int]
    size_mm: float
    quiet_modules: int = 1
    page_mm: tuple[float, float] = A4_MM
    margin_mm: float = 12.0
    gap_mm: float = 11.0  # between cells: both cells' cut marks (1 + 4 mm each) fit
    label_mm: float = 6.0  # label band under each marker, and the header band
    cut_mm: float = 4.0  # length of each cut-mark arm (1 mm clear of the quiet zone)

    def __post_init__(self) -> None:
        object.__setattr__(self, "dictionary", canonical_dictionary_name(self.dictionary))
        if not (math.isfinite(self.size_mm) and self.size_mm > 0):
            raise MarkerServoError(
                f"marker size must be a positive number of mm, got {self.size_mm}"
            )
        if self.quiet_modules < 1:
            raise MarkerServoError("the quiet zone must be at least one module wide")
        if not self.ids:
            raise MarkerServoError("give at least one marker id")
        for i in self.ids:
            check_marker_id(self.dictionary, i)

    @property
    def modules(self) -> int:
        """Modules across the black square: bits + the 1-module black border."""
        return int(marker_image(self.dictionary, int(self.ids[0])).shape[0])

    @property
    def module_mm(self) -> float:
        return self.size_mm / self.modules

    @property
    def tile_mm(self) -> float:
        """Black square plus the quiet zone on both sides."""
        return self.size_mm + 2 * self.quiet_modules * self.module_mm


@dataclass(frozen=True)
class Placement:
    """One marker on a page: lower-left corner of its black square, from the page's
    lower-left corner (PDF convention, y up), in mm."""

    page: int
    id: int
    x_mm: float
    y_mm: float


def plan_sheet(spec: SheetSpec) -> list[Placement]:
    """Grid of cells (tile + label), row by row from the top, as many pages as needed."""
    pw, ph = spec.page_mm
    cell_w = spec.tile_mm
    cell_h = spec.tile_mm + spec.label_mm
    usable_w = pw - 2 * spec.margin_mm
    head = spec.label_mm + 1.0 + spec.cut_mm  # page header, then the top cut marks
    usable_h = ph - 2 * spec.margin_mm - head
    cols = int((usable_w + spec.gap_mm) // (cell_w + spec.gap_mm))
    rows = int((usable_h + spec.gap_mm) // (cell_h + spec.gap_mm))
    if cols < 1 or rows < 1:
        biggest = min(usable_w, usable_h - spec.label_mm) / (
            1 + 2 * spec.quiet_modules / spec.modules
        )
        raise MarkerServoError(
            f"a {spec.size_mm:g} mm marker with its quiet zone does not fit on a "
            f"{pw:g}x{ph:g} mm page; the largest that fits is {math.floor(biggest)} mm"
        )
    # Centre the grid horizontally so both margins are equal.
    used_w = cols * cell_w + (cols - 1) * spec.gap_mm
    x0 = (pw - used_w) / 2.0
    top = ph - spec.margin_mm - head
    out = []
    per_page = cols * rows
    q = spec.quiet_modules * spec.module_mm
    for k, marker_id in enumerate(spec.ids):
        page, slot = divmod(k, per_page)
        r, c = divmod(slot, cols)
        cell_x = x0 + c * (cell_w + spec.gap_mm)
        cell_top = top - r * (cell_h + spec.gap_mm)
        # black square: inside the tile by the quiet zone; the label sits under the tile.
        out.append(Placement(page, int(marker_id), cell_x + q, cell_top - spec.tile_mm + q))
    return out


def marker_path(
    dictionary: str, marker_id: int, x_mm: float, y_mm: float, size_mm: float
) -> MplPath:
    """All black modules of one marker as one compound path (mm, y up).

    One path filled once: separate adjacent squares would show hairline seams where the
    renderer anti-aliases their shared edges.
    """
    from matplotlib.path import Path as MplPath

    bits = marker_image(dictionary, marker_id) < 128  # True = black, row 0 at the top
    n = bits.shape[0]
    m = size_mm / n
    verts: list[tuple[float, float]] = []
    codes: list[np.uint8] = []
    for r in range(n):
        c = 0
        while c < n:
            if not bits[r, c]:
                c += 1
                continue
            c0 = c
            while c < n and bits[r, c]:
                c += 1
            x1, x2 = x_mm + c0 * m, x_mm + c * m  # one run of black modules in this row
            y2 = y_mm + (n - r) * m
            y1 = y2 - m
            verts += [(x1, y1), (x2, y1), (x2, y2), (x1, y2), (x1, y1)]
            codes += [
                MplPath.MOVETO,
                MplPath.LINETO,
                MplPath.LINETO,
                MplPath.LINETO,
                MplPath.CLOSEPOLY,
            ]
    return MplPath(np.asarray(verts), np.asarray(codes, dtype=np.uint8))


def _cut_marks(spec: SheetSpec, p: Placement) -> list[NDArray[np.float64]]:
    """L-shaped marks pointing at the quiet zone's corners, 1 mm clear of them."""
    q = spec.quiet_modules * spec.module_mm
    x1, y1 = p.x_mm - q, p.y_mm - q
    x2, y2 = p.x_mm + spec.size_mm + q, p.y_mm + spec.size_mm + q
    a, g = spec.cut_mm, 1.0
    lines = []
    for cx, sx in ((x1, -1), (x2, 1)):
        for cy, sy in ((y1, -1), (y2, 1)):
            lines.append(np.array([[cx + sx * g, cy], [cx + sx * (g + a), cy]]))  # horizontal
            lines.append(np.array([[cx, cy + sy * g], [cx, cy + sy * (g + a)]]))  # vertical
    return lines


def _label_points(text: str, width_mm: float) -> float:
    """Font size (pt) at which ``text`` fits ``width_mm``: 7 pt, smaller for small markers.

    DejaVu Sans averages about 0.6 em per character; 1 pt = 25.4/72 mm.
    """
    fits = width_mm / (0.6 * len(text) * MM_PER_INCH / 72.0)
    return max(3.0, min(7.0, fits))


def sheet_figures(spec: SheetSpec) -> list[Figure]:
    """One matplotlib Figure per page, drawn in mm on an axes that fills the page exactly."""
    from matplotlib.patches import PathPatch

    pw, ph = spec.page_mm
    placements = plan_sheet(spec)
    pages = max(p.page for p in placements) + 1
    figs = []
    for page in range(pages):
        from matplotlib.figure import Figure

        fig = Figure(figsize=(pw / MM_PER_INCH, ph / MM_PER_INCH))
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))  # data units = mm on the paper
        ax.set_xlim(0, pw)
        ax.set_ylim(0, ph)
        ax.set_axis_off()
        header = (
            f"{spec.dictionary}   marker size {spec.size_mm:g} mm (black square edge)   "
            f"page {page + 1}/{pages}\nprint at 100 % / actual size, not 'fit to page'"
        )
        ax.text(spec.margin_mm, ph - spec.margin_mm + 1.0, header, fontsize=6, va="top", ha="left")
        # A 50 mm ruler to check the printer kept the scale.
        ry = ph - spec.margin_mm - 4.5
        rx = pw - spec.margin_mm - 50.0
        ax.plot([rx, rx + 50.0], [ry, ry], color="black", lw=0.6)
        for t in (rx, rx + 50.0):
            ax.plot([t, t], [ry - 1.0, ry + 1.0], color="black", lw=0.6)
        ax.text(rx + 25.0, ry + 1.2, "50 mm", fontsize=6, ha="center", va="bottom")
        for p in (p for p in placements if p.page == page):
            path = marker_path(spec.dictionary, p.id, p.x_mm, p.y_mm, spec.size_mm)
            ax.add_patch(
                PathPatch(path, facecolor="black", edgecolor="none", lw=0, gid=f"marker-{p.id}")
            )
            for line in _cut_marks(spec, p):
                ax.plot(line[:, 0], line[:, 1], color="0.35", lw=0.4, solid_capstyle="butt")
            q = spec.quiet_modules * spec.module_mm
            label = f"id {p.id}   {spec.dictionary}   {spec.size_mm:g} mm"
            ax.text(
                p.x_mm + spec.size_mm / 2.0,
                p.y_mm - q - 1.0,
                label,
                fontsize=_label_points(label, spec.tile_mm - 2.0),
                ha="center",
                va="top",
            )
        figs.append(fig)
    return figs


def write_pdf(spec: SheetSpec, path: str | Path) -> int:
    """Write the sheet as a multi-page PDF; returns the number of pages."""
    from matplotlib.backends.backend_pdf import PdfPages

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    figs = sheet_figures(spec)
    try:
        with PdfPages(
            out, metadata={"Title": f"{spec.dictionary} markers", "Creator": "markerservo"}
        ) as pdf:
            for fig in figs:
                pdf.savefig(fig)
    except OSError as exc:
        raise MarkerServoError(f"cannot write {out}: {exc}") from exc
    return len(figs)


def png_name(dictionary: str, marker_id: int) -> str:
    return f"{canonical_dictionary_name(dictionary)}_id{marker_id}.png"


def marker_png(
    spec: SheetSpec, marker_id: int, min_dpi: float = 300.0
) -> tuple[NDArray[np.uint8], float]:
    """Bitmap with quiet zone, and the DPI at which it prints at the true size.

    Whole pixels per module (no resampling blur); as many as reach ``min_dpi``.
    """
    ppm = max(1, math.ceil(min_dpi * spec.module_mm / MM_PER_INCH))
    img = marker_image(spec.dictionary, marker_id, pixels_per_bit=ppm)
    img = np.pad(img, spec.quiet_modules * ppm, constant_values=255)
    dpi = ppm * MM_PER_INCH / spec.module_mm
    return img, dpi


def write_pngs(spec: SheetSpec, folder: str | Path, min_dpi: float = 300.0) -> list[Path]:
    """One PNG per id (``DICT_5X5_250_id0.png``) whose pHYs DPI makes it print true size."""
    from matplotlib.image import imsave

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for marker_id in spec.ids:
        img, dpi = marker_png(spec, int(marker_id), min_dpi)
        p = out / png_name(spec.dictionary, int(marker_id))
        try:
            # Pillow (through matplotlib) writes the DPI into the PNG pHYs chunk.
            imsave(p, img, cmap="gray", vmin=0, vmax=255, dpi=dpi)
        except OSError as exc:
            raise MarkerServoError(f"cannot write {p}: {exc}") from exc
        paths.append(p)
    return paths
