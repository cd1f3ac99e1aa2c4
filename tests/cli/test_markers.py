"""``markerservo markers generate`` writes true-scale PDFs and PNG folders."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from markerservo.cli import main as cli_main
from markerservo.markers import Detector
from tests.test_sheets import PT_PER_MM, filled_paths, pdf_pages


def main(argv: list[str]) -> int:
    try:
        return cli_main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def test_generate_pdf_as_in_the_issue(tmp_path: Path) -> None:
    out = tmp_path / "sheet.pdf"
    args = ["markers", "generate", "--dict", "5X5_250", "--ids", "0-9", "--size-mm", "100"]
    assert main([*args, "--out", str(out)]) == 0
    pages = pdf_pages(out)
    assert len(pages) == 10  # a 100 mm marker with its quiet zone: one per A4 page
    for page in pages:
        (marker,) = [p for p in filled_paths(page) if len(p) > 3]
        pts = np.vstack(marker)
        assert (pts.max(0) - pts.min(0)) == pytest.approx([100 * PT_PER_MM] * 2, abs=1e-3)


def test_generate_png_folder(tmp_path: Path) -> None:
    out = tmp_path / "pngs"
    assert main(["markers", "generate", "-d", "4X4_50", "--ids", "1,5", "--out", f"{out}/"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["DICT_4X4_50_id1.png", "DICT_4X4_50_id5.png"]
    img = cv2.imread(str(out / names[1]))
    assert [d.id for d in Detector("4X4_50").detect(img)] == [5]


def test_generate_user_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["markers", "generate"]
    assert main([*base, "--ids", "250", "--out", str(tmp_path / "a.pdf")]) == 1
    assert "0..249" in capsys.readouterr().err
    assert main([*base, "--size-mm", "400", "--out", str(tmp_path / "a.pdf")]) == 1
    assert "largest" in capsys.readouterr().err
    assert main([*base, "--out", str(tmp_path / "a.svg")]) == 1
    assert main([*base, "--page", "b5", "--out", str(tmp_path / "a.pdf")]) == 1
    assert main([*base, "--dict", "nope", "--out", str(tmp_path / "a.pdf")]) == 1
    assert "valid names" in capsys.readouterr().err
    assert not (tmp_path / "a.pdf").exists()
