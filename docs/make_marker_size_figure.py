"""Draw docs/marker_size.png: which edge ``--marker-size`` / ``--size-mm`` measures.

.venv/bin/python docs/make_marker_size_figure.py
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import FancyArrowPatch, Rectangle

from markerservo.markers import marker_image

OUT = Path(__file__).resolve().parent / "marker_size.png"


def main() -> None:
    bits = marker_image("DICT_5X5_250", 0)  # 7x7 modules: 5 bits + 1-module black border
    n = bits.shape[0]
    q = 1  # quiet zone, modules
    fig, ax = plt.subplots(figsize=(5.2, 4.4), dpi=100)
    # Paper (the quiet zone) in light grey so its edge is visible on a white page.
    ax.add_patch(
        Rectangle((-q, -q), n + 2 * q, n + 2 * q, facecolor="0.93", edgecolor="0.6", lw=1, ls="--")
    )
    ax.imshow(
        bits, cmap="gray", vmin=0, vmax=255, extent=(0, n, 0, n), interpolation="nearest", zorder=2
    )
    # The size arrow across the black square's bottom edge, below the paper.
    y = -q - 0.9
    for x in (0, n):
        ax.plot([x, x], [0, y - 0.3], color="tab:red", lw=1, ls=":", zorder=3)
    ax.add_patch(
        FancyArrowPatch(
            (0, y), (n, y), arrowstyle="<->", mutation_scale=16, color="tab:red", lw=1.8
        )
    )
    ax.text(
        n / 2,
        y - 0.35,
        "marker size (edge of the black square)",
        color="tab:red",
        ha="center",
        va="top",
        fontsize=11,
    )
    # The quiet zone width on the right.
    ax.add_patch(
        FancyArrowPatch(
            (n, n / 2),
            (n + q, n / 2),
            arrowstyle="<->",
            mutation_scale=10,
            color="tab:blue",
            lw=1.2,
            zorder=4,
        )
    )
    ax.text(
        n + q + 0.15,
        n / 2,
        "white quiet zone\n(grey here)\n≥ 1 module",
        color="tab:blue",
        ha="left",
        va="center",
        fontsize=9,
    )
    # Marker frame: origin at the centre, x right, y up, z out of the page.
    c = n / 2
    ax.annotate(
        "",
        (c + 1.6, c),
        (c, c),
        arrowprops={"arrowstyle": "->", "color": "tab:orange", "lw": 2},
        zorder=5,
    )
    ax.annotate(
        "",
        (c, c + 1.6),
        (c, c),
        arrowprops={"arrowstyle": "->", "color": "tab:green", "lw": 2},
        zorder=5,
    )
    ax.text(
        c + 1.7, c, "x", color="tab:orange", fontsize=11, va="center", zorder=5, fontweight="bold"
    )
    ax.text(
        c, c + 1.7, "y", color="tab:green", fontsize=11, ha="center", zorder=5, fontweight="bold"
    )
    ax.plot([c], [c], "o", color="tab:orange", ms=5, zorder=5)
    ax.text(
        -q,
        n + q + 0.3,
        "DICT_5X5_250 id 0: 5x5 bits + 1-module black border = 7 modules",
        fontsize=9,
        va="bottom",
    )
    ax.set_xlim(-q - 0.5, n + q + 3.2)
    ax.set_ylim(y - 1.3, n + q + 1.0)
    ax.set_aspect("equal")
    ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(OUT, dpi=100)
    print(f"wrote {OUT} ({OUT.stat().st_size // 1024} KiB)")
    assert np.asarray(plt.imread(OUT)).shape[0] > 0


if __name__ == "__main__":
    main()
