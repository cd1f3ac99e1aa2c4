"""Calibration boards: the PDF is true scale and the rasterised page is found as a board."""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from markerservo.boards import (
    BoardSpec,
    board_image,
    make_board,
    parse_pair,
    plan_board,
    write_board_pdf,
)
from markerservo.calibration import find_corners
from markerservo.cli import main as cli_main
from markerservo.errors import MarkerServoError
from tests.test_sheets import PT_PER_MM, filled_paths, pdf_pages, rasterize


def main(argv: list[str]) -> int:
    try:
        return cli_main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def media_box_mm(path: Path) -> tuple[float, float]:
    m = re.search(rb"/MediaBox \[ 0 0 ([\d.]+) ([\d.]+) \]", path.read_bytes())
    assert m is not None
    return float(m.group(1)) / PT_PER_MM, float(m.group(2)) / PT_PER_MM


def page_raster(path: Path, px_per_pt: float = 2.0) -> np.ndarray:
    """The board and its markers (every filled path but the page background), rasterised."""
    (page,) = pdf_pages(path)
    polys = [p for path_ in filled_paths(page) if len(path_) > 3 for p in path_]  # no page bg
    return rasterize(polys, px_per_pt)


def test_chessboard_pdf_is_true_scale_and_detected(tmp_path: Path) -> None:
    spec = BoardSpec.chessboard((8, 6), 0.02)
    out = tmp_path / "board.pdf"
    lay = write_board_pdf(spec, out)
    assert lay.page == "a4"
    assert media_box_mm(out) == pytest.approx(lay.page_mm, abs=0.01)
    (page,) = pdf_pages(out)
    (squares,) = [p for p in filled_paths(page) if len(p) > 3]
    assert len(squares) == len(spec.black_squares()) == 32  # 9 x 7 squares, corners black
    for sq in squares:  # every black square is exactly 20 mm on paper
        ext = sq.max(axis=0) - sq.min(axis=0)
        assert ext == pytest.approx([20 * PT_PER_MM] * 2, abs=1e-3)
    pts = np.vstack(squares)
    assert pts.max(0) - pts.min(0) == pytest.approx([180 * PT_PER_MM, 140 * PT_PER_MM], abs=1e-3)
    found = find_corners(rasterize(squares), spec)
    assert not isinstance(found, str)
    img_pts, obj_pts = found
    assert img_pts.shape == (48, 2) and obj_pts.shape == (48, 3)
    # corner spacing on the raster (2 px per pt) is the square: 20 mm
    step = np.linalg.norm(np.diff(img_pts.reshape(6, 8, 2), axis=1), axis=2)
    assert step.mean() / 2.0 / PT_PER_MM == pytest.approx(20.0, rel=2e-3)


def test_charuco_pdf_is_true_scale_and_detected(tmp_path: Path) -> None:
    spec = make_board("charuco", 0.03, squares="5x7", marker=0.022, dictionary="5X5_100")
    out = tmp_path / "charuco.pdf"
    lay = write_board_pdf(spec, out)
    assert lay.page == "a4" and lay.page_mm == (210.0, 297.0)
    (page,) = pdf_pages(out)
    paths = [p for p in filled_paths(page) if len(p) > 3]
    assert len(paths) == 1 + len(spec.marker_squares()) == 1 + 17  # squares + 17 markers
    for path in paths[1:]:  # each marker's black square is 22 mm
        pts = np.vstack(path)
        assert pts.max(0) - pts.min(0) == pytest.approx([22 * PT_PER_MM] * 2, abs=1e-3)
    img = page_raster(out)
    found = find_corners(img, spec)
    assert not isinstance(found, str)
    img_pts, obj_pts = found
    assert len(img_pts) == spec.corner_count == 24
    # The detected corners are a similarity of the board: fit one and check the scale.
    src = np.ascontiguousarray(obj_pts[:, :2], np.float32)
    M, _ = cv2.estimateAffinePartial2D(src, img_pts.astype(np.float32), method=cv2.LMEDS)
    scale = float(np.hypot(M[0, 0], M[1, 0]))  # raster px per metre
    assert scale / 2.0 / PT_PER_MM / 1000.0 == pytest.approx(1.0, rel=2e-3)


def stroked_segments(content: str) -> list[tuple[float, float, float, float]]:
    """Every two-point stroked line (x0, y0, x1, y1) in PDF points."""
    pat = r"([\d.]+) ([\d.]+) m\s*\n([\d.]+) ([\d.]+) l\s*\nS"
    return [(float(a), float(b), float(c), float(d)) for a, b, c, d in re.findall(pat, content)]


@pytest.mark.parametrize("squares", [(4, 3), (8, 6), (5, 7)])
def test_ruler_is_50_mm_under_the_board(tmp_path: Path, squares: tuple[int, int]) -> None:
    spec = BoardSpec("chessboard", squares, 0.02)
    out = tmp_path / "b.pdf"
    lay = write_board_pdf(spec, out)
    (page,) = pdf_pages(out)
    (ruler,) = [s for s in stroked_segments(page) if s[1] == s[3]]  # the horizontal one
    x0, y0, x1, _ = ruler
    assert (x1 - x0) / PT_PER_MM == pytest.approx(50.0, abs=1e-3)
    assert 10.0 <= y0 / PT_PER_MM < lay.y_mm - 8.0  # inside the page margin, under the label


def test_board_texture_matches_the_spec() -> None:
    spec = BoardSpec.charuco((7, 5), 0.04, 0.03, "DICT_5X5_100")
    tex = board_image(spec, 40, 1.0)
    assert tex.shape == (7 * 40, 9 * 40)
    found = find_corners(tex, spec)
    assert not isinstance(found, str)
    img_pts, obj_pts = found
    # pixel centres: board point (X, Y) m is at pixel 40 + X / 0.04 * 40 - 0.5
    expect = 40 + obj_pts[:, :2] / 0.04 * 40 - 0.5
    assert np.abs(img_pts - expect).max() < 0.1
    chess = BoardSpec.chessboard((6, 4), 0.05)
    tex = board_image(chess, 32, 0.5)
    assert tex.shape == (5 * 32 + 32, 7 * 32 + 32)
    assert tex[16, 16] == 0 and tex[16 + 32, 16] == 255 and tex[0, 0] == 255


def test_page_choice_and_errors() -> None:
    assert plan_board(BoardSpec.chessboard((8, 6), 0.02)).page == "a4"
    big = BoardSpec.charuco((7, 5), 0.04, 0.03)  # 280 x 200 mm: A3 landscape
    lay = plan_board(big)
    assert (lay.page, lay.page_mm) == ("a3", (420.0, 297.0))
    with pytest.raises(MarkerServoError, match="does not fit on A4"):
        plan_board(big, "a4")
    with pytest.raises(MarkerServoError, match="does not fit on A3"):
        plan_board(BoardSpec.chessboard((8, 6), 0.08))  # seed 002's board: 720 x 560 mm
    with pytest.raises(MarkerServoError, match="unknown page"):
        plan_board(big, "b5")


def test_bad_board_specs() -> None:
    assert parse_pair("8x6", "x") == (8, 6) and parse_pair("7X5", "x") == (7, 5)
    with pytest.raises(MarkerServoError, match="WxH"):
        parse_pair("8 by 6", "--corners")
    with pytest.raises(MarkerServoError, match="smaller than the square"):
        BoardSpec.charuco((7, 5), 0.04, 0.05)
    with pytest.raises(MarkerServoError, match="has only 50"):
        BoardSpec.charuco((12, 10), 0.02, 0.015, "DICT_4X4_50")
    with pytest.raises(MarkerServoError, match="marker size"):
        make_board("charuco", 0.04, squares="7x5")
    with pytest.raises(MarkerServoError, match="only for ChArUco"):
        make_board("chessboard", 0.04, corners="8x6", marker=0.03)
    with pytest.raises(MarkerServoError, match="size once"):
        make_board("chessboard", 0.04, corners="8x6", squares="9x7")
    with pytest.raises(MarkerServoError, match="positive"):
        BoardSpec.chessboard((8, 6), -0.02)
    with pytest.raises(MarkerServoError, match="unknown board kind"):
        make_board("circles", 0.04, corners="8x6")


def test_markers_board_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "board.pdf"
    args = ["markers", "board", "--kind", "chessboard", "--corners", "8x6", "--square-mm", "20"]
    assert main([*args, "--out", str(out)]) == 0
    assert "A4" in capsys.readouterr().err
    (page,) = pdf_pages(out)
    (squares,) = [p for p in filled_paths(page) if len(p) > 3]
    assert len(squares) == 32
    out2 = tmp_path / "charuco.pdf"
    args = ["markers", "board", "--kind", "charuco", "--squares", "7x5", "--square-mm", "40"]
    assert main([*args, "--marker-mm", "30", "--dict", "DICT_5X5_100", "--out", str(out2)]) == 0
    assert media_box_mm(out2) == pytest.approx((420.0, 297.0), abs=0.01)  # A3 landscape
    assert main([*args, "--out", str(tmp_path / "x.pdf")]) == 1  # no --marker-mm
    assert "marker size" in capsys.readouterr().err
    big = ["markers", "board", "--corners", "8x6", "--square-mm", "80", "--out", str(out)]
    assert main(big) == 1
    assert "does not fit" in capsys.readouterr().err
    assert main([*big[:-3], "20", "--out", str(tmp_path / "b.png")]) == 1
    assert ".pdf" in capsys.readouterr().err
