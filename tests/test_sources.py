"""Image sources: what SOURCE arguments resolve to, and how frames are read."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from markerservo.errors import MarkerServoError
from markerservo.sources import Frame, Unreadable, iter_frames, open_sources, read_image, resolve


def test_resolve_kinds(tmp_path: Path) -> None:
    (tmp_path / "b.PNG").write_bytes(b"")
    (tmp_path / "a.jpg").write_bytes(b"")
    (tmp_path / "c.mp4").write_bytes(b"")
    (tmp_path / ".hidden.png").write_bytes(b"")
    (tmp_path / "readme.md").write_text("x")
    (tmp_path / "sub").mkdir()
    got = [(s.kind, Path(str(s.target)).name) for s in resolve(str(tmp_path))]
    assert got == [("image", "a.jpg"), ("image", "b.PNG"), ("video", "c.mp4")]
    assert [(s.kind, s.target) for s in resolve("0")] == [("webcam", 0)]
    assert [(s.kind, s.target) for s in resolve(" 12")] == [("webcam", 12)]
    with pytest.raises(MarkerServoError, match=r"nope\.png"):
        open_sources([str(tmp_path / "a.jpg"), str(tmp_path / "nope.png")])
    with pytest.raises(MarkerServoError, match="no image or video"):
        open_sources([str(tmp_path / "sub")])
    with pytest.raises(MarkerServoError, match="at least one"):
        open_sources([])


def test_16_bit_and_gray_images_are_read_as_they_are(tmp_path: Path) -> None:
    img16 = (np.arange(64 * 48, dtype=np.uint32).reshape(48, 64) * 20).astype(np.uint16)
    cv2.imwrite(str(tmp_path / "deep.png"), img16)
    back = read_image(tmp_path / "deep.png")
    assert back is not None and back.dtype == np.uint16 and np.array_equal(back, img16)
    gray = np.full((10, 12), 77, np.uint8)
    cv2.imwrite(str(tmp_path / "g.png"), gray)
    g = read_image(tmp_path / "g.png")
    assert g is not None and g.shape == (10, 12)
    (tmp_path / "bad.png").write_bytes(b"garbage")
    assert read_image(tmp_path / "bad.png") is None


def test_frames_in_order_with_unreadable_ones_reported(tmp_path: Path) -> None:
    for name in ("1.png", "3.png"):
        cv2.imwrite(str(tmp_path / name), np.zeros((4, 4), np.uint8))
    (tmp_path / "2.png").write_bytes(b"garbage")
    items = list(iter_frames(open_sources([str(tmp_path)])))
    assert [type(i).__name__ for i in items] == ["Frame", "Unreadable", "Frame"]
    assert isinstance(items[1], Unreadable) and items[1].source.endswith("2.png")
    f = items[2]
    assert isinstance(f, Frame) and f.index == 0 and f.stamp is None and f.name == "3.png"


def test_frame_names_for_outputs() -> None:
    img = np.zeros((2, 2), np.uint8)
    assert Frame(img, "dir/x.jpg", 0).name == "x.jpg"
    assert Frame(img, "dir/clip.mp4", 12, 0.4).name == "clip_000012.png"
    assert Frame(img, 0, 7, 0.2).name == "camera0_000007.png"
