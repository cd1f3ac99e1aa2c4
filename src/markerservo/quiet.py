"""Keep OpenCV's and FFmpeg's own messages off the terminal: the CLI says what went wrong
in its own words (one ``warning:`` or ``error:`` line naming the file).

Both libraries print from C straight to file descriptor 2 (a missing webcam gave six
lines, a corrupt mp4 nine). OpenCV's logger and FFmpeg's log level are switched off the
documented way. What is left (libjpeg's "Corrupt JPEG data", which no setting reaches;
FFmpeg when something started it before ``quiet_libraries`` ran) is caught around each
decoding call (``captured_stderr``) and its words go into our warning: the user still
learns why a file could not be read.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager

# AV_LOG_QUIET. OpenCV reads it when its FFmpeg backend first opens a file or camera. Not
# "errors only": with this variable set OpenCV logs through its own callback, which prints
# to stdout (buffered, so no fd-2 capture could catch it) and would pollute --json -.
_FFMPEG_QUIET = "-8"


def quiet_libraries() -> None:
    """Silence OpenCV's logger and FFmpeg (via OpenCV), unless the user asked for their
    output with ``OPENCV_LOG_LEVEL`` / ``OPENCV_FFMPEG_LOGLEVEL`` (kept for debugging)."""
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", _FFMPEG_QUIET)
    if "OPENCV_LOG_LEVEL" in os.environ:
        return
    cv2 = sys.modules.get("cv2")
    if cv2 is None:
        # read when OpenCV is first imported, so a command that never uses it never
        # imports it here (``markerservo --help`` stays fast); children inherit it
        os.environ["OPENCV_LOG_LEVEL"] = "SILENT"
    else:
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)


@contextmanager
def captured_stderr() -> Iterator[list[str]]:
    """Redirect fd 2 for the block; the list it yields then holds the lines C code wrote.

    Text that carries terminal escapes (a progress bar redrawn from another thread while
    fd 2 was borrowed) is written back unchanged: it was ours, not the library's."""
    lines: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            data = tmp.read()
    if b"\x1b" in data:
        os.write(2, data)
        return
    lines.extend(ln.strip() for ln in data.decode(errors="replace").splitlines() if ln.strip())
