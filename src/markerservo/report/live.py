"""``--view``: the live camera feed with overlay beside the error plots, in a window.

matplotlib's TkAgg backend is the viewer: matplotlib is already a dependency and Tk ships
with CPython, so a live window costs nothing extra to install. Without a display the
window cannot open and ``LiveView`` says so; every command works headless without it.
"""

from __future__ import annotations

import math
import os
import time
from collections import deque
from typing import Any

import numpy as np
from numpy.typing import NDArray

from markerservo.errors import MarkerServoError


def _backend() -> str:
    if os.name != "nt" and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise MarkerServoError(
            "--view needs a display (DISPLAY is not set); run without --view: the run "
            "directory's video.mp4 and plots show the same"
        )
    return "TkAgg"


class LiveView:
    """A window with the annotated frame and the distance/heading error so far.

    ``backend="Agg"`` draws into an off-screen canvas (tests, or rendering the view to a
    file); the default opens a Tk window. Redraws are throttled to ``max_fps`` wall-clock
    frames per second so the view never slows the loop much.
    """

    def __init__(self, title: str = "markerservo", backend: str | None = None,
                 max_fps: float = 15.0, history: int = 3000) -> None:  # fmt: skip
        import matplotlib

        chosen = backend or _backend()
        if chosen != "Agg":
            try:
                matplotlib.use(chosen, force=True)
            except (ImportError, RuntimeError) as exc:
                raise MarkerServoError(f"--view cannot open a {chosen} window: {exc}") from exc
        from matplotlib.figure import Figure

        self._interactive = chosen != "Agg"
        if self._interactive:
            import matplotlib.pyplot as plt

            self._plt: Any = plt
            self.fig = plt.figure(title, figsize=(11, 4.5))
            plt.ion()
            plt.show(block=False)
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            self.fig = Figure(figsize=(11, 4.5))
            FigureCanvasAgg(self.fig)
        gs = self.fig.add_gridspec(2, 2, width_ratios=(1.35, 1))
        self.ax_img = self.fig.add_subplot(gs[:, 0])
        self.ax_img.set_axis_off()
        self.ax_d = self.fig.add_subplot(gs[0, 1])
        self.ax_th = self.fig.add_subplot(gs[1, 1], sharex=self.ax_d)
        self.ax_d.set_ylabel("e_d (m)")
        self.ax_th.set_ylabel("e_θ (deg)")
        self.ax_th.set_xlabel("time (s)")
        for ax in (self.ax_d, self.ax_th):
            ax.grid(True, alpha=0.3)
        self.ax_d.axhspan(-0.05, 0.05, color="tab:green", alpha=0.15)
        self.ax_th.axhspan(-10, 10, color="tab:green", alpha=0.15)
        (self._line_d,) = self.ax_d.plot([], [], color="tab:blue")
        (self._line_th,) = self.ax_th.plot([], [], color="tab:orange")
        self._image: Any = None
        self._t: deque[float] = deque(maxlen=history)
        self._d: deque[float] = deque(maxlen=history)
        self._th: deque[float] = deque(maxlen=history)
        self._period = 1.0 / max_fps
        self._last_draw = -math.inf
        self.closed = False
        self.frames_drawn = 0

    def update(self, t: float, image_bgr: NDArray[Any] | None, distance_error: float,
               heading_error_rad: float, state: str = "") -> None:  # fmt: skip
        """Add one step; redraw if the throttle allows. Raises KeyboardInterrupt when the
        user closes the window, so the run stops the robot and writes its directory."""
        if self._interactive and not self._plt.fignum_exists(self.fig.number):
            self.closed = True
            raise KeyboardInterrupt
        self._t.append(t)
        self._d.append(distance_error)
        self._th.append(
            math.degrees(heading_error_rad) if math.isfinite(heading_error_rad) else math.nan
        )
        now = time.monotonic()
        if image_bgr is None or now - self._last_draw < self._period:
            return
        self._last_draw = now
        rgb = np.ascontiguousarray(image_bgr[:, :, ::-1])
        if self._image is None:
            self._image = self.ax_img.imshow(rgb)
        else:
            self._image.set_data(rgb)
        self.ax_img.set_title(f"t = {t:.1f} s   {state}")
        self._line_d.set_data(self._t, self._d)
        self._line_th.set_data(self._t, self._th)
        for ax in (self.ax_d, self.ax_th):
            ax.relim()
            ax.autoscale_view()
        self.fig.canvas.draw_idle()
        if self._interactive:
            self.fig.canvas.flush_events()
        else:
            self.fig.canvas.draw()
        self.frames_drawn += 1

    def snapshot(self) -> NDArray[np.uint8]:
        """The view as an RGB image (what the window shows)."""
        self.fig.canvas.draw()
        buf = np.asarray(self.fig.canvas.buffer_rgba())  # type: ignore[attr-defined]
        return np.ascontiguousarray(buf[:, :, :3])

    def close(self) -> None:
        if self._interactive and not self.closed:
            self._plt.close(self.fig)
        self.closed = True
