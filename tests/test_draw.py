"""Overlay text: the dark outline must hug the letters (OpenCV 5 widens thick strokes)."""

from __future__ import annotations

import numpy as np

from markerservo.draw import put_text


def test_text_outline_stays_aligned_with_the_letters() -> None:
    img = np.full((40, 600, 3), 128, np.uint8)
    put_text(img, "v +0.100 m/s  vy +0.030 m/s  w -0.20 rad/s  e_th +5.7 deg", (5, 25), 0.6)
    gray = img[..., 1].astype(int)
    white_cols = np.flatnonzero((gray > 220).any(axis=0))
    dark_cols = np.flatnonzero((gray < 40).any(axis=0))
    assert white_cols.size and dark_cols.size
    # the outline is at most a couple of pixels wider than the text on either side
    assert dark_cols[-1] - white_cols[-1] <= 2
    assert white_cols[0] - dark_cols[0] <= 2


def test_text_at_the_image_edge_is_clipped_not_an_error() -> None:
    img = np.zeros((20, 50, 3), np.uint8)
    put_text(img, "a long label that runs off the image", (-30, 10))
    put_text(img, "off", (100, 100))
    assert img.max() > 0


def test_lines_drawn_at_once_are_the_lines_drawn_one_by_one() -> None:
    """The run video's HUD: one mask and one blend for all its lines, the same pixels."""
    from markerservo.draw import put_lines

    rng = np.random.default_rng(3)
    base = rng.integers(0, 255, (120, 320, 3), dtype=np.uint8)
    lines = [("state TRACK", (6, 18)), ("e_d +0.123 m  e_th -4.2 deg", (6, 40)),
             ("v +0.061 m/s  w -0.07 rad/s", (6, 62)), ("off the edge", (300, 84))]  # fmt: skip
    one_by_one, at_once = base.copy(), base.copy()
    for text, org in lines:
        put_text(one_by_one, text, org, 0.5, (0, 220, 255))
    put_lines(at_once, lines, 0.5, (0, 220, 255))
    assert np.array_equal(one_by_one, at_once)
    assert not np.array_equal(at_once, base)
