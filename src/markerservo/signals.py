"""Ctrl-C, SIGTERM and SIGHUP: when they may land, so that nothing is left half written.

The command's entry point (``__main__.py``) takes them before anything heavy is imported:
SIGINT raises KeyboardInterrupt (even when the process inherited it ignored, as a
background job of a script does), SIGTERM and SIGHUP raise ``errors.Interrupted``, and
all three are blocked, i.e. held by the kernel. The root command releases them as soon as
it knows which command runs; a simulator run keeps them held until its run directory
exists and its first step is done (``runner``), so an interrupt at any instant leaves a
complete run directory; ``held()`` holds them again around each step and the report.
Only the main thread can take signals; elsewhere these functions do nothing.

A mask is per thread, and the kernel hands a process's signal to any thread that does not
block it: a thread started while the signals were free (a process pool's manager thread,
a library's) takes it, and Python then runs the handler in the main thread, held or not.
So the handlers hold too: while the main thread holds the signals, a signal that reaches
them anyway is kept and raised when the hold ends, as the kernel would have done.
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


class _Kept:
    """The first signal a handler kept while the main thread held the signals (only the
    main thread, which runs every Python handler, touches it)."""

    signum: int | None = None


def _holding() -> bool:
    """The main thread's mask holds the signals now (the state ``take``, ``release`` and
    ``held`` set)."""
    return signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, ())


def _raise(signum: int) -> None:
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Interrupted(signal.Signals(signum).name)


def _handler(signum: int, _frame: object) -> None:
    if _holding():  # another thread took it: keep it for the end of the hold
        if _Kept.signum is None:  # one interrupt ends the command; the first one says why
            _Kept.signum = signum
        return
    _raise(signum)


def _deliver() -> None:
    """Raise a signal a handler kept, once the signals are no longer held."""
    if _Kept.signum is not None and not _holding():
        signum, _Kept.signum = _Kept.signum, None
        _raise(signum)


def install() -> None:
    """SIGINT raises KeyboardInterrupt, SIGTERM and SIGHUP raise ``Interrupted``."""
    if not _main_thread():
        return
    for sig in HELD:
        signal.signal(sig, _handler)


def take() -> None:
    """``install`` the handlers and hold the three signals (until ``release``)."""
    install()
    if _main_thread():
        signal.pthread_sigmask(signal.SIG_BLOCK, HELD)


def release() -> None:
    """Deliver a held signal now (it raises here) and any later one when it comes."""
    if _main_thread():
        signal.pthread_sigmask(signal.SIG_UNBLOCK, HELD)
        _deliver()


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
        _deliver()
