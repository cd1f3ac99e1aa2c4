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
