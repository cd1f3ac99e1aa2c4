"""``detect --view`` (seed 000 task 1's live feed): same code off-screen, clear error headless."""

from __future__ import annotations

from pathlib import Path

import pytest

from markerservo.cli import main
from markerservo.report import live


def test_view_runs_the_live_window_code_on_an_off_screen_canvas(
    real_data: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    drawn: list[int] = []
    original = live.LiveView.update

    def counting_update(self: live.LiveView, *args: object, **kwargs: object) -> None:
        original(self, *args, **kwargs)  # type: ignore[arg-type]
        drawn.append(self.frames_drawn)

    monkeypatch.setattr(live, "_backend", lambda: "Agg")
    monkeypatch.setattr(live.LiveView, "update", counting_update)
    photos = real_data / "apriltag"
    code = main(["detect", str(photos / "test_image.png"), "--dict", "apriltag_36h11", "--view"])
    assert code == 0
    assert drawn == [1]


def test_view_without_a_display_fails_in_one_line(
    real_data: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code = main(["detect", str(real_data / "apriltag" / "test_image.png"), "--view"])
    assert code == 1
    assert "needs a display" in capsys.readouterr().err
