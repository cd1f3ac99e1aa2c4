"""Ctrl-C, SIGTERM and SIGHUP: when they may land, so that nothing is left half written.

The command's entry point (``__main__.py``) takes them before anything heavy is imported:
SIGINT raises KeyboardInterrupt (even when the process inherited it ignored, as a
background job of a script does), SIGTERM and SIGHUP raise ``errors.Interrupted``, and
all three are blocked, i.e. held by the kernel. The root command releases them as soon as
it knows which command runs; a simulator run keeps them held until its run directory
exists and its first step is done (``runner``), so an interrupt at any instant leaves a
complete run directory; ``held()`` holds them again around each step and the report.
Only the main thread can take signals; elsewhere these functions do nothing.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from markerservo.errors import Interrupted

HELD = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _interrupt(signum: int, _frame: object) -> None:
    raise Interrupted(signal.Signals(signum).name)


def install() -> None:
    """SIGINT raises KeyboardInterrupt, SIGTERM and SIGHUP raise ``Interrupted``."""
    if not _main_thread():
        return
    signal.signal(signal.SIGINT, signal.default_int_handler)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _interrupt)


def take() -> None:
    """``install`` the handlers and hold the three signals (until ``release``)."""
    install()
    if _main_thread():
        signal.pthread_sigmask(signal.SIG_BLOCK, HELD)


def release() -> None:
    """Deliver a held signal now (it raises here) and any later one when it comes."""
    if _main_thread():
        signal.pthread_sigmask(signal.SIG_UNBLOCK, HELD)


@contextmanager
def held() -> Iterator[None]:
    """Hold the signals inside the block; one that arrives meanwhile is delivered when the
    block ends (if they were not held before it), never halfway through what it writes."""
    if not _main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, HELD)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
