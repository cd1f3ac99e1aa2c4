"""Image sources: what SOURCE arguments resolve to, and how frames are read."""

from __future__ import annotations

import io
import struct
import warnings
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from markerservo.errors import DetectionError, MarkerServoError
from markerservo.imageheader import Header, read_header
from markerservo.sources import (
    Frame,
    Unreadable,
    iter_frames,
    open_sources,
    read_image,
    resolve,
    to_detectable,
)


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


# --- issue 13: deep images, bombs, videos that stop early ---


def test_float_and_signed_images_become_8_bit_by_their_range() -> None:
    ramp = np.linspace(0.0, 1.0, 256, dtype=np.float32).reshape(16, 16)
    assert np.array_equal(to_detectable(ramp), np.rint(ramp * 255))  # 0..1 as is
    wide = ramp.astype(np.float64) * 2e4 - 1e4  # -1e4..1e4: stretched onto 0..255
    got = to_detectable(wide)
    assert got.dtype == np.uint8 and got.min() == 0 and got.max() == 255
    signed = (np.arange(16 * 16, dtype=np.int16).reshape(16, 16) - 128) * 100
    got = to_detectable(signed)
    assert got.dtype == np.uint8 and (got[0, 0], got[-1, -1]) == (0, 255)
    assert np.all(np.diff(got.ravel().astype(int)) >= 0)  # order kept
    assert to_detectable(np.full((4, 4), 200, np.int32)).tolist() == [[200] * 4] * 4
    deep = np.full((4, 4, 3), 4095, np.uint16)
    assert to_detectable(deep).dtype == np.uint16 and np.array_equal(to_detectable(deep), deep)
    assert to_detectable(np.zeros((4, 4, 2), np.uint8)).shape == (4, 4)  # grey + alpha


def test_nan_and_inf_pixels_take_the_extreme_finite_values_without_warnings() -> None:
    img = np.array([[0.2, np.nan, np.inf], [-np.inf, 0.6, 0.4]], np.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = to_detectable(img)
    # finite range 0.2..0.6 is inside 0..1, so it is read as 0..255; NaN and -inf -> 0.2
    assert got.tolist() == [[51, 51, 153], [51, 153, 102]]
    with pytest.raises(DetectionError, match="no finite pixel"):
        to_detectable(np.full((3, 3), np.nan, np.float32))
    huge = np.array([[-np.finfo(np.float64).max, np.finfo(np.float64).max]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert to_detectable(huge).tolist() == [[0, 255]]  # hi - lo overflows; halves do not


@pytest.mark.parametrize(
    ("ext", "dtype", "channels", "bytes_per_pixel"),
    [(".png", np.uint8, 3, 3), (".png", np.uint16, 1, 2), (".jpg", np.uint8, 3, 3),
     (".tiff", np.float32, 3, 12), (".tiff", np.int16, 1, 2), (".bmp", np.uint8, 3, 3),
     (".webp", np.uint8, 3, 3), (".pfm", np.float32, 1, 4), (".hdr", np.float32, 3, 12),
     (".ppm", np.uint8, 3, 3), (".pgm", np.uint16, 1, 2), (".jp2", np.uint8, 3, 3),
     (".gif", np.uint8, 3, 3), (".sr", np.uint8, 3, 3)],
)  # fmt: skip
def test_the_header_gives_the_size_of_every_format_opencv_reads(
    ext: str, dtype: type, channels: int, bytes_per_pixel: int
) -> None:
    img = np.zeros((37, 53, channels) if channels > 1 else (37, 53), dtype)
    ok, buf = cv2.imencode(ext, img)
    assert ok
    head = read_header(io.BytesIO(buf.tobytes()))
    assert head == Header(53, 37, bytes_per_pixel)


def _png(width: int, height: int) -> bytes:
    ihdr = b"IHDR" + struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    idat = b"IDAT" + zlib.compress(bytes(1 << 16))
    chunks = (ihdr, idat, b"IEND")
    body = b"".join(
        struct.pack(">I", len(c) - 4) + c + struct.pack(">I", zlib.crc32(c)) for c in chunks
    )
    return b"\x89PNG\r\n\x1a\n" + body


def test_a_decompression_bomb_is_refused_before_it_is_decoded(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(_png(60000, 60000))
    decoded: list[str] = []
    monkeypatch.setattr(cv2, "imread", lambda *a: decoded.append(a[0]))  # must not be called
    with pytest.raises(DetectionError, match=r"60000x60000 pixels \(3600 Mpixel\)"):
        read_image(bomb)
    (item,) = iter_frames(open_sources([str(bomb)]))
    assert isinstance(item, Unreadable) and "scale it down" in item.reason
    assert decoded == []
    big_float = tmp_path / "big.pfm"  # 24 Mpixel is allowed, but not as float RGB
    big_float.write_bytes(b"PF\n6000 4000\n-1.0\n")
    with pytest.raises(DetectionError, match="MiB decoded"):
        read_image(big_float)


def test_a_four_channel_float_tiff_is_read(tmp_path: Path) -> None:
    img = np.dstack([np.full((8, 9), v, np.float32) for v in (0.1, 0.5, 0.9, 1.0)])
    assert cv2.imwrite(str(tmp_path / "f.tiff"), img)
    (frame,) = iter_frames(open_sources([str(tmp_path / "f.tiff")]))
    assert isinstance(frame, Frame) and frame.image.dtype == np.uint8
    assert frame.image.shape[:2] == (8, 9)


def _clip(path: Path, frames: int, fourcc: str = "MJPG") -> None:
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 10.0, (64, 48))
    assert vw.isOpened()
    rng = np.random.default_rng(frames)
    for _ in range(frames):  # noise: each frame is big, so a cut lands between frames
        vw.write(rng.integers(0, 256, (48, 64, 3), dtype=np.uint8))
    vw.release()


def test_a_video_that_stops_before_its_advertised_end_says_so(tmp_path: Path) -> None:
    clip = tmp_path / "clip.avi"
    _clip(clip, 20)
    whole = list(iter_frames(open_sources([str(clip)])))
    assert len(whole) == 20 and all(isinstance(f, Frame) for f in whole)
    data = clip.read_bytes()
    clip.write_bytes(data[: len(data) * 7 // 10])
    *frames, last = iter_frames(open_sources([str(clip)]))
    assert frames and all(isinstance(f, Frame) for f in frames)
    assert isinstance(last, Unreadable) and last.index == len(frames)
    assert f"after {len(frames)} of the 20 frames it advertises" in last.reason
    # --max-frames stopping early is not a truncation
    assert all(isinstance(f, Frame) for f in iter_frames(open_sources([str(clip)]), 3))


def test_a_video_that_cannot_be_opened_says_why_in_our_words(tmp_path: Path) -> None:
    clip = tmp_path / "clip.mp4"
    clip.write_bytes(b"\x00\x00\x00\x18ftypmp42" + bytes(4000))
    (item,) = iter_frames(open_sources([str(clip)]))
    assert isinstance(item, Unreadable) and item.reason.startswith("it cannot be opened")
    assert "@ 0x" not in item.reason and "[" not in item.reason
    (cam,) = iter_frames(open_sources(["97"]))
    assert isinstance(cam, Unreadable) and "no such camera" in cam.reason
