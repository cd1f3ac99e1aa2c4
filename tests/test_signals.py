"""The signals are held in the main thread even when another thread takes them: the
kernel gives a process's signal to any thread that does not block it, and Python then runs
the handler in the main thread, in the middle of whatever it holds the signals for."""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator

import pytest

from markerservo import signals
from markerservo.errors import Interrupted


@pytest.fixture
def handlers() -> Iterator[None]:
    """The project's handlers for one test; the test process's own ones back after it."""
    if threading.current_thread() is not threading.main_thread():
        pytest.fail("signal tests must run in the main thread")
    saved = {s: signal.getsignal(s) for s in signals.HELD}
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, ())
    signals.install()
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        for s, h in saved.items():
            signal.signal(s, h)
        signals._Kept.signum = None


@pytest.fixture
def free_thread() -> Iterator[threading.Thread]:
    """A thread started while the signals are free: it does not block them."""
    stop = threading.Event()
    t = threading.Thread(target=stop.wait, name="started-while-free")
    t.start()
    yield t
    stop.set()
    t.join()


def _signal_via(thread: threading.Thread, signum: int) -> int | None:
    """Send ``signum`` to ``thread`` and wait until the main thread's handler has run: it
    kept the signal (returned) or raised."""
    assert thread.ident is not None
    signal.pthread_kill(thread.ident, signum)
    deadline = time.monotonic() + 20.0
    while signals._Kept.signum is None:
        if time.monotonic() > deadline:
            raise AssertionError("the handler never ran")
        # Python runs a handler when the main thread next checks for signals; another
        # thread's GIL hand-offs can defer the bytecode loop's check (pytest-xdist's I/O
        # thread does), pthread_sigmask checks on return. The mask is left as it is.
        signal.pthread_sigmask(signal.SIG_BLOCK, ())
    return signals._Kept.signum


def test_a_signal_another_thread_takes_lands_when_the_block_ends(
    handlers: None, free_thread: threading.Thread
) -> None:
    kept_inside = []
    with pytest.raises(Interrupted, match="SIGTERM"), signals.held():
        kept_inside.append(_signal_via(free_thread, signal.SIGTERM))
        kept_inside.append("block finished")
    assert kept_inside == [signal.SIGTERM, "block finished"]
    assert signals._Kept.signum is None


def test_ctrl_c_taken_elsewhere_waits_for_release(
    handlers: None, free_thread: threading.Thread
) -> None:
    signals.take()
    with signals.held():  # a block inside the command-wide hold does not deliver it
        assert _signal_via(free_thread, signal.SIGINT) == signal.SIGINT
    assert signals._Kept.signum == signal.SIGINT
    with pytest.raises(KeyboardInterrupt):
        signals.release()
    assert signals._Kept.signum is None


def test_free_signals_raise_at_once(handlers: None) -> None:
    signals.release()
    with pytest.raises(Interrupted, match="SIGTERM"):
        signal.raise_signal(signal.SIGTERM)
