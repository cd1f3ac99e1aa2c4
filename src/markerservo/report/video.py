"""H.264 MP4 writer (PyAV + libx264) that browsers and the usual players can open.

OpenCV's wheels ship without an H.264 encoder (``VideoWriter`` with ``avc1`` silently
falls back or fails), so video goes through PyAV, the maintained FFmpeg binding, which
bundles libx264. Output is yuv420p (the only chroma layout every browser decodes), even
width and height (a yuv420p requirement; odd frames are padded, not cropped), and the
``moov`` atom is moved to the front (``+faststart``) so a browser can start playing before
the whole file has arrived.

``BackgroundVideo`` encodes on a worker thread, so that a run's loop does not wait for
x264: the loop hands over a job that makes the frame (the overlay is drawn there too) and
goes on; a bounded queue blocks the loop when the worker falls behind, so no frame is
dropped and memory stays bounded.
"""

from __future__ import annotations

import contextlib
import math
import queue
import signal
import threading
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from types import TracebackType
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.draw import as_bgr
from markerservo.errors import MarkerServoError, OutputError
from markerservo.signals import HELD

CODEC = "libx264"


def h264_available() -> bool:
    """True when PyAV is importable and its FFmpeg has the libx264 encoder."""
    try:
        import av
    except ImportError:
        return False
    return CODEC in av.codecs_available


def _even(n: int) -> int:
    return n + (n % 2)


class VideoWriter:
    """Stream BGR frames into an H.264 ``.mp4`` file at a constant frame rate.

    The size is fixed by ``width``/``height`` or, when omitted, by the first frame. A frame of
    another size is resized to it (a camera that changes resolution mid-run still gives a
    playable file). Odd sizes are padded by one black row/column.

    ``crf``, ``preset`` and ``tune`` are x264's; ``threads``: x264's threads (0: as many as
    it likes, which on a loaded machine compete with the caller).

    >>> with VideoWriter("run/video.mp4", fps=30) as vw:   # doctest: +SKIP
    ...     vw.write(frame_bgr)
    """

    def __init__(
        self,
        path: str | Path,
        fps: float,
        width: int | None = None,
        height: int | None = None,
        *,
        crf: int = 23,
        preset: str = "veryfast",
        tune: str | None = None,
        threads: int = 0,
    ) -> None:
        if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
            raise MarkerServoError(f"video frame rate must be a positive number, got {fps!r}")
        if (width is None) != (height is None):
            raise MarkerServoError("give both video width and height, or neither")
        if width is not None and height is not None and (width < 2 or height < 2):
            raise MarkerServoError(f"video size must be at least 2x2 pixels, got {width}x{height}")
        try:
            import av
        except ImportError as exc:  # pragma: no cover - av is a hard dependency
            raise MarkerServoError(
                "PyAV is not installed, so no H.264 video can be written: pip install av"
            ) from exc
        if CODEC not in av.codecs_available:
            raise MarkerServoError(
                "this FFmpeg build (PyAV "
                f"{av.__version__}) has no libx264 encoder, so no H.264 video can be written; "
                "install the PyAV wheel from PyPI (it bundles libx264) or pass --no-video"
            )
        self.path = Path(path)
        self.fps = float(fps)
        self.frames = 0
        self._av = av
        self._crf = int(crf)
        self._preset = preset
        self._tune = tune
        self._threads = int(threads)
        self._size: tuple[int, int] | None = (width, height) if width and height else None
        self._container: Any = None
        self._stream: Any = None
        self._closed = False

    # -- lifecycle -------------------------------------------------------------------------

    def _open(self, width: int, height: int) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._container = self._av.open(
                str(self.path), mode="w", format="mp4", options={"movflags": "+faststart"}
            )
        except OSError as exc:
            raise MarkerServoError(f"cannot write video {self.path}: {exc}") from exc
        rate = Fraction(self.fps).limit_denominator(1001)
        stream = self._container.add_stream(CODEC, rate=rate)
        stream.width = _even(width)
        stream.height = _even(height)
        stream.pix_fmt = "yuv420p"
        stream.time_base = Fraction(1, 1) / rate
        stream.codec_context.time_base = stream.time_base
        options = {"crf": str(self._crf), "preset": self._preset}
        if self._tune:
            options["tune"] = self._tune
        stream.options = options
        stream.codec_context.thread_count = self._threads
        self._stream = stream

    def write(self, frame_bgr: NDArray[Any]) -> None:
        """Append one frame (BGR, gray or BGRA uint8; uint16 is scaled down)."""
        if self._closed:
            raise MarkerServoError(f"video {self.path} is already closed; no more frames")
        img = np.asarray(frame_bgr)
        if img.ndim not in (2, 3) or img.shape[0] < 1 or img.shape[1] < 1:
            raise MarkerServoError(
                f"a video frame must be an HxW or HxWxC image, got shape {img.shape}"
            )
        if img.dtype != np.uint8 and img.dtype != np.uint16:
            raise MarkerServoError(f"a video frame must be uint8 (or uint16), got {img.dtype}")
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            img = as_bgr(img)  # a copy; a BGR frame is only read
        if self._size is None:
            self._size = (img.shape[1], img.shape[0])
        if self._stream is None:
            self._open(*self._size)
        w, h = self._size
        if (img.shape[1], img.shape[0]) != (w, h):
            img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
        if w % 2 or h % 2:
            img = np.pad(img, ((0, h % 2), (0, w % 2), (0, 0)))
        # OpenCV's BT.601 limited-range I420, as swscale's bgr24 -> yuv420p, at a fraction of
        # its cost (and the frame's pixels are read once, here)
        yuv = np.asarray(cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_BGR2YUV_I420), np.uint8)
        frame = self._av.VideoFrame.from_ndarray(yuv, format="yuv420p")
        frame.pts = self.frames
        try:
            for packet in self._stream.encode(frame):
                self._container.mux(packet)
        except (OSError, self._av.error.FFmpegError) as exc:  # e.g. no space left
            raise OutputError(f"cannot write video {self.path}: {exc}") from exc
        self.frames += 1

    def close(self) -> None:
        """Flush the encoder and finish the file. Safe to call twice; no frames: no file."""
        if self._closed:
            return
        self._closed = True
        if self._container is None:
            return
        try:
            try:
                for packet in self._stream.encode(None):
                    self._container.mux(packet)
            finally:
                self._container.close()  # +faststart rewrites the whole file here
        except (OSError, self._av.error.FFmpegError) as exc:
            raise OutputError(f"cannot finish video {self.path}: {exc}") from exc

    def discard(self) -> None:
        """Give up a video that cannot be finished (its file would not play): close what
        can be closed and remove the file."""
        self._closed = True
        if self._container is not None:
            with contextlib.suppress(Exception):
                self._container.close()
        self.path.unlink(missing_ok=True)

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def size(self) -> tuple[int, int] | None:
        """(width, height) of the encoded frames (after padding), once known."""
        if self._size is None:
            return None
        return _even(self._size[0]), _even(self._size[1])

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


FrameJob = Callable[[], NDArray[Any]]


class BackgroundVideo:
    """A ``VideoWriter`` fed by a worker thread.

    ``submit(job)`` queues a callable that returns the frame (drawing included) and
    returns at once, or blocks while ``max_pending`` jobs wait (back-pressure: nothing is
    dropped, memory is bounded). A job must not touch anything the caller changes later
    (hand it copies). An error in the worker (a full disk: ``OutputError``) is raised in
    the caller's thread by the next ``submit`` or by ``close``, which also waits for the
    queued frames and finishes the file. ``frames`` counts the frames submitted.
    """

    def __init__(self, writer: VideoWriter, max_pending: int = 8) -> None:
        self.writer = writer
        self.path = writer.path
        self.frames = 0
        self._jobs: queue.Queue[FrameJob | None] = queue.Queue(maxsize=max(1, max_pending))
        self._error: BaseException | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._work, name="video-writer", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        # Ctrl-C and SIGTERM are the main thread's: taken here, they would land in the
        # middle of a step that holds them there (markerservo.signals)
        signal.pthread_sigmask(signal.SIG_BLOCK, HELD)
        while True:
            job = self._jobs.get()
            if job is None:
                return
            if self._error is not None:
                continue  # drain: the file is given up, the caller is told
            try:
                self.writer.write(job())
            except BaseException as exc:  # surfaced in the caller's thread
                self._error = exc

    def _raise(self) -> None:
        if self._error is not None:
            exc, self._error = self._error, None
            raise exc

    def submit(self, job: FrameJob) -> None:
        """Queue one frame (blocks while the queue is full)."""
        if self._closed:
            raise MarkerServoError(f"video {self.path} is already closed; no more frames")
        self._raise()
        self._jobs.put(job)
        self.frames += 1

    def write(self, frame_bgr: NDArray[Any]) -> None:
        """Queue a copy of one frame (the caller may reuse its buffer)."""
        img = np.array(frame_bgr, copy=True)
        self.submit(lambda: img)

    def _join(self) -> None:
        if self._thread.is_alive():
            self._jobs.put(None)
            self._thread.join()

    def close(self) -> None:
        """Encode what is queued and finish the file (the worker's error, if any, raised
        here). Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self._join()
        if self._error is not None:
            self.writer.discard()
            self._raise()
        self.writer.close()

    def discard(self) -> None:
        """Stop the worker and remove the unfinished file."""
        self._closed = True
        self._error = self._error or MarkerServoError("discarded")  # drop what is queued
        self._join()
        self._error = None
        self.writer.discard()

    @property
    def closed(self) -> bool:
        return self._closed


def read_video(path: str | Path) -> tuple[str, list[NDArray[np.uint8]]]:
    """(codec name, decoded BGR frames) of a video file; for tests and `summarize`."""
    import av

    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            codec = str(stream.codec_context.name)
            frames = [
                np.asarray(f.to_ndarray(format="bgr24"), dtype=np.uint8)
                for f in container.decode(stream)
            ]
    except (OSError, IndexError) as exc:
        raise MarkerServoError(f"cannot read video {path}: {exc}") from exc
    return codec, frames
