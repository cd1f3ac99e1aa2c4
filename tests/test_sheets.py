"""Printable sheets: the PDF's vector marker is true size and decodes; PNGs carry their DPI."""

from __future__ import annotations

import math
import re
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from markerservo.errors import MarkerServoError
from markerservo.markers import Detector
from markerservo.sheets import (
    A4_MM,
    SheetSpec,
    _cut_marks,
    marker_png,
    plan_sheet,
    write_pdf,
    write_pngs,
)

PT_PER_MM = 72.0 / 25.4


def pdf_pages(path: Path) -> list[str]:
    """Decompressed content streams of a matplotlib PDF (one per page, in order)."""
    data = path.read_bytes()
    out = []
    for m in re.finditer(rb"stream\r?\n(.*?)endstream", data, re.S):
        try:
            text = zlib.decompress(m.group(1)).decode("latin1")
        except zlib.error:
            continue  # fonts etc.
        if " re W n" in text:  # a page's content stream (clipped to the page)
            out.append(text)
    return out


def filled_paths(content: str) -> list[list[np.ndarray]]:
    """Every filled path as its list of closed polygons (PDF points)."""
    paths: list[list[np.ndarray]] = []
    polys: list[np.ndarray] = []
    cur: list[tuple[float, float]] = []
    for line in content.splitlines():
        tok = line.split()
        if len(tok) == 3 and tok[2] in ("m", "l"):
            if tok[2] == "m" and cur:
                polys.append(np.array(cur))
                cur = []
            cur.append((float(tok[0]), float(tok[1])))
        elif tok == ["h"]:
            if cur:
                polys.append(np.array(cur))
                cur = []
        elif tok in (["f"], ["f*"]):
            if cur:
                polys.append(np.array(cur))
            if polys:
                paths.append(polys)
            polys, cur = [], []
        elif tok and tok[-1] in ("S", "n", "B"):
            polys, cur = [], []
    return paths


def rasterize(polys: list[np.ndarray], px_per_pt: float = 2.0) -> np.ndarray:
    """Black polygons on white with a white margin, y flipped to image rows."""
    pts = np.vstack(polys)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    margin = 0.3 * (hi - lo).max()
    w = math.ceil((hi[0] - lo[0] + 2 * margin) * px_per_pt)
    h = math.ceil((hi[1] - lo[1] + 2 * margin) * px_per_pt)
    img = np.full((h, w), 255, np.uint8)
    for p in polys:
        x = (p[:, 0] - lo[0] + margin) * px_per_pt
        y = h - (p[:, 1] - lo[1] + margin) * px_per_pt
        cv2.fillPoly(img, [np.round(np.c_[x, y] * 16).astype(np.int32)], 0, cv2.LINE_8, shift=4)
    return img


def test_pdf_markers_are_true_size_and_decode(tmp_path: Path) -> None:
    spec = SheetSpec("5X5_250", [3, 7, 74], 50.0)
    out = tmp_path / "sheet.pdf"
    assert write_pdf(spec, out) == 1
    assert re.search(rb"/MediaBox \[ 0 0 595\.27\d* 841\.88\d* \]", out.read_bytes())
    (page,) = pdf_pages(out)
    markers = [p for p in filled_paths(page) if len(p) > 3]  # many runs of modules
    assert len(markers) == 3
    det = Detector("5X5_250")
    found = []
    for polys in markers:
        pts = np.vstack(polys)
        extent = pts.max(axis=0) - pts.min(axis=0)
        # the black square's edge is exactly 50 mm on paper (1e-3 pt is far below a dot)
        assert extent == pytest.approx([50 * PT_PER_MM] * 2, abs=1e-3)
        (d,) = det.detect(rasterize(polys), "gray")
        found.append(d.id)
    assert sorted(found) == [3, 7, 74]


def test_pdf_pages_and_placements(tmp_path: Path) -> None:
    big = SheetSpec("5X5_250", list(range(10)), 100.0)
    assert write_pdf(big, tmp_path / "big.pdf") == 10
    assert len(pdf_pages(tmp_path / "big.pdf")) == 10
    small = SheetSpec("DICT_APRILTAG_36h11", list(range(30)), 25.0)
    pl = plan_sheet(small)
    per_page = sum(p.page == 0 for p in pl)
    assert max(p.page for p in pl) + 1 == math.ceil(30 / per_page)
    assert write_pdf(small, tmp_path / "small.pdf") == math.ceil(30 / per_page)


@pytest.mark.parametrize("size", [20.0, 45.0, 100.0, 140.0])
def test_layout_keeps_quiet_zones_and_cut_marks_clear(size: float) -> None:
    spec = SheetSpec("5X5_250", list(range(40)), size)
    q = spec.quiet_modules * spec.module_mm
    assert q == pytest.approx(size / 7)  # one module of a 5x5 marker (5 bits + 2 border)
    pw, ph = A4_MM
    for page in {p.page for p in plan_sheet(spec)}:
        pl = [p for p in plan_sheet(spec) if p.page == page]
        tiles = [(p.x_mm - q, p.y_mm - q, p.x_mm + size + q, p.y_mm + size + q) for p in pl]
        for x1, y1, x2, y2 in tiles:  # tile and its label band inside the page margins
            assert x1 >= spec.margin_mm - 1e-9 and x2 <= pw - spec.margin_mm + 1e-9
            assert y1 - spec.label_mm >= spec.margin_mm - 1e-9 and y2 <= ph - spec.margin_mm
        for i, p in enumerate(pl):
            for line in _cut_marks(spec, p):
                for j, (x1, y1, x2, y2) in enumerate(tiles):
                    inside = (
                        (line[:, 0] > x1 + 1e-9)
                        & (line[:, 0] < x2 - 1e-9)
                        & (line[:, 1] > y1 + 1e-9)
                        & (line[:, 1] < y2 - 1e-9)
                    )
                    assert not inside.any(), (i, j)  # no mark on any quiet zone


def test_bad_sheet_requests() -> None:
    with pytest.raises(MarkerServoError, match="largest that fits is 144 mm"):
        plan_sheet(SheetSpec("5X5_250", [0], 200.0))
    with pytest.raises(MarkerServoError, match=r"ids 0\.\.249"):
        SheetSpec("5X5_250", [250], 50.0)
    with pytest.raises(MarkerServoError, match="positive"):
        SheetSpec("5X5_250", [1], -5.0)
    with pytest.raises(MarkerServoError, match="unknown marker dictionary"):
        SheetSpec("5X5_999", [1], 50.0)


def png_pixels_per_metre(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    i = data.index(b"pHYs")
    x, y, unit = struct.unpack(">IIB", data[i + 4 : i + 13])
    assert unit == 1  # metres
    return x, y


def test_pngs_decode_and_print_at_true_size(tmp_path: Path) -> None:
    spec = SheetSpec("apriltag_36h11", [0, 22, 586], 80.0)
    paths = write_pngs(spec, tmp_path / "pngs")
    assert [p.name for p in paths] == [
        "DICT_APRILTAG_36h11_id0.png",
        "DICT_APRILTAG_36h11_id22.png",
        "DICT_APRILTAG_36h11_id586.png",
    ]
    det = Detector("apriltag_36h11")
    for marker_id, p in zip(spec.ids, paths, strict=True):
        img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        (d,) = det.detect(img, "gray")
        assert d.id == marker_id
        ppm_x, ppm_y = png_pixels_per_metre(p)
        assert ppm_x == ppm_y
        assert img.shape[1] / ppm_x == pytest.approx(spec.tile_mm / 1000, rel=2e-3)
        # the black square spans size_mm: measure the detected edge in pixels
        edge_px = np.linalg.norm(d.corners[1] - d.corners[0])
        assert edge_px / ppm_x == pytest.approx(0.080, rel=5e-3)
        ref, dpi = marker_png(spec, marker_id)
        assert dpi >= 300 and np.array_equal(img, ref)
        band = ref.shape[0] // (spec.modules + 2)  # quiet zone: one module of white
        for side in (ref[:band], ref[-band:], ref[:, :band], ref[:, -band:]):
            assert (side == 255).all()
