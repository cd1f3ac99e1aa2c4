"""VideoWriter: H.264 that keeps the frames, other sizes and gray frames, bad input."""

from __future__ import annotations

import math
from pathlib import Path

import av
import numpy as np
import pytest

from markerservo.errors import MarkerServoError
from markerservo.report import VideoWriter
from markerservo.report.video import read_video


def _frame(i: int, w: int = 160, h: int = 120) -> np.ndarray:
    img = np.full((h, w, 3), (60, 90, 120), dtype=np.uint8)
    x = 10 + 2 * i
    img[30:70, x : x + 30] = 255
    return img


def test_video_is_h264_and_preserves_frames(tmp_path: Path) -> None:
    frames = [_frame(i, 161, 121) for i in range(30)]  # odd size: must be padded
    path = tmp_path / "v.mp4"
    with VideoWriter(path, fps=30) as vw:
        for f in frames:
            vw.write(f)
    assert vw.closed and vw.size == (162, 122)
    vw.close()  # idempotent
    codec, decoded = read_video(path)
    assert codec == "h264"
    assert len(decoded) == 30
    assert decoded[0].shape == (122, 162, 3)
    diff = np.mean(
        [np.abs(d[:121, :161].astype(int) - f).mean() for d, f in zip(decoded, frames, strict=True)]
    )
    assert diff < 6.0, diff
    with av.open(str(path)) as c:
        stream = c.streams.video[0]
        assert stream.codec_context.pix_fmt == "yuv420p"
        assert float(stream.average_rate) == pytest.approx(30.0)
    data = path.read_bytes()
    assert data.index(b"moov") < data.index(b"mdat"), "moov atom not first: +faststart missing"


def test_video_resizes_other_sizes_and_accepts_gray(tmp_path: Path) -> None:
    with VideoWriter(tmp_path / "v.mp4", fps=10, width=64, height=48) as vw:
        vw.write(np.zeros((100, 100, 3), np.uint8))
        vw.write(np.full((48, 64), 200, np.uint8))
    _, decoded = read_video(tmp_path / "v.mp4")
    assert [d.shape for d in decoded] == [(48, 64, 3)] * 2
    assert abs(float(decoded[1].mean()) - 200) < 5


@pytest.mark.parametrize("fps", [0, -1, math.nan])
def test_video_rejects_bad_rate(tmp_path: Path, fps: float) -> None:
    with pytest.raises(MarkerServoError, match="frame rate"):
        VideoWriter(tmp_path / "v.mp4", fps=fps)


def test_video_rejects_bad_frames_and_writes_after_close(tmp_path: Path) -> None:
    vw = VideoWriter(tmp_path / "v.mp4", fps=30)
    with pytest.raises(MarkerServoError, match="uint8"):
        vw.write(np.zeros((10, 10, 3), np.float32))
    vw.write(np.zeros((10, 10, 3), np.uint8))
    vw.close()
    with pytest.raises(MarkerServoError, match="closed"):
        vw.write(np.zeros((10, 10, 3), np.uint8))
