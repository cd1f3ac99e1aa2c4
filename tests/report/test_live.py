"""--view's live window, drawn off-screen with the same code (Agg canvas instead of Tk)."""

from __future__ import annotations

import numpy as np
import pytest

from markerservo.errors import MarkerServoError
from markerservo.report.live import LiveView


def test_live_view_draws_the_frame_and_the_errors() -> None:
    view = LiveView(backend="Agg", max_fps=1e9)
    blank = view.snapshot().copy()
    frame = np.zeros((48, 64, 3), np.uint8)
    frame[:, :, 2] = 255  # pure red in BGR
    for k in range(5):
        view.update(0.1 * k, frame, 1.0 - 0.2 * k, 0.1, state="TRACK")
    shot = view.snapshot()
    assert view.frames_drawn == 5
    assert np.abs(shot.astype(int) - blank.astype(int)).sum() > 0
    # the camera frame shows as red (RGB) somewhere in the left panel
    left = shot[:, : shot.shape[1] // 2]
    red = (left[:, :, 0] > 200) & (left[:, :, 1] < 60) & (left[:, :, 2] < 60)
    assert red.mean() > 0.05
    _t, line_d = view._line_d.get_data()
    assert list(line_d) == pytest.approx([1.0, 0.8, 0.6, 0.4, 0.2])
    view.close()


def test_live_view_without_a_display_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(MarkerServoError, match="needs a display"):
        LiveView()
