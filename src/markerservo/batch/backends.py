"""Where the runs of a batch execute: this process, a pool of worker processes on this
machine, or a Ray cluster. Each backend maps a picklable module-level function over items
and yields ``(index, result)`` as runs finish; the caller orders them by index, so a table
does not depend on which worker finished first.

A worker runs many items in one process: it imports the simulator once (forked from a
parent that has it imported, or once per Ray worker) and OpenCV runs single-threaded in
it (``cv2.setNumThreads(1)``): the parallelism is the workers', and N busy workers each
spawning OpenCV threads would only contend for the same cores.

Interrupting the consumer (Ctrl-C) closes the generator: the pool's workers are
terminated (Ray's tasks cancelled, its session shut down) before the exception reaches
the caller, which still has every result yielded so far.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import socket
from collections import deque
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

from markerservo import signals
from markerservo.errors import MarkerServoError

T = TypeVar("T")
R = TypeVar("R")


class Backend(Protocol):
    name: str

    def run(self, fn: Callable[[T], R], items: Sequence[T]) -> Generator[tuple[int, R], None, None]:
        """``(i, fn(items[i]))`` for every item, in the order they finish."""
        ...


def single_threaded_opencv() -> int:
    """One OpenCV thread in a worker (the module docstring says why); the count before."""
    import cv2

    old = int(cv2.getNumThreads())
    cv2.setNumThreads(1)
    return old


def _worker_init() -> None:
    """A pool worker: Ctrl-C goes to the parent only (it decides and terminates the
    workers), SIGTERM ends the worker at once; the parent's held signals are let go."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM, signal.SIGHUP})
    single_threaded_opencv()


def _indexed(job: tuple[int, Callable[[Any], Any], Any]) -> tuple[int, Any]:
    i, fn, item = job
    return i, fn(item)


def default_jobs() -> int:
    """The cores this process may run on (a container's or ``taskset``'s, not the host's)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


@dataclass
class LocalBackend:
    """``jobs`` worker processes on this machine; one job runs in this process."""

    jobs: int = 0  # 0: one per core
    name: str = "local"

    def workers(self, n_items: int) -> int:
        return max(1, min(self.jobs or default_jobs(), n_items))

    def run(self, fn: Callable[[T], R], items: Sequence[T]) -> Generator[tuple[int, R], None, None]:
        if self.workers(len(items)) == 1:
            import cv2

            # this process is the worker; its OpenCV is as it was once the batch is done
            before = single_threaded_opencv()
            try:
                for i, item in enumerate(items):
                    yield i, fn(item)
            finally:
                cv2.setNumThreads(before)
            return
        # fork where there is one: the workers start with the parent's imports done
        ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else None)
        # created with the signals held: the pool's helper threads inherit the mask, so a
        # Ctrl-C is delivered to the main thread, not to one of them
        with signals.held():
            pool = ctx.Pool(self.workers(len(items)), initializer=_worker_init)
        try:
            jobs = [(i, fn, item) for i, item in enumerate(items)]
            yield from pool.imap_unordered(_indexed, jobs, chunksize=1)
            pool.close()
        finally:
            with signals.held():  # a second Ctrl-C must not leave workers behind
                pool.terminate()  # after close(): the workers are done; else stop them now
                pool.join()


def _ray() -> Any:
    try:
        import ray
    except ImportError:
        raise MarkerServoError(
            "--backend ray needs Ray, which is not installed: pip install 'markerservo[ray]' "
            "(or pip install 'ray>=2.9'), or use --backend local"
        ) from None
    return ray


def check_address(address: str, timeout_s: float = 5.0) -> None:
    """A Ray address that cannot be reached is one line now, not a minute of retries in
    ``ray.init``. ``auto`` and ``local`` are Ray's own words, checked by Ray."""
    if address in ("auto", "local"):
        return
    host, _, port = address.removeprefix("ray://").rstrip("/").rpartition(":")
    how = ("start one with `ray start --head` and pass the address it prints, e.g. "
           "--address 10.0.0.5:6379, or leave --address out for a local Ray instance")  # fmt: skip
    if not host or not port.isdigit():
        raise MarkerServoError(f"--address {address}: give HOST:PORT of a Ray cluster; {how}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise MarkerServoError(
            f"--address {address}: no Ray cluster answers there ({exc.strerror or exc}); {how}"
        ) from None


def _ray_call(fn: Callable[[Any], Any], i: int, item: Any) -> tuple[int, Any]:
    single_threaded_opencv()
    return i, fn(item)


@dataclass
class RayBackend:
    """One Ray task per item, on the cluster at ``address`` (None: a local instance with
    ``jobs`` CPUs). At most ``jobs`` tasks in flight when given (0: as many as the cluster
    schedules). The cluster's nodes need markerservo installed, the same version."""

    address: str | None = None
    jobs: int = 0
    name: str = "ray"

    def run(self, fn: Callable[[T], R], items: Sequence[T]) -> Generator[tuple[int, R], None, None]:
        ray = _ray()
        if self.address is not None:
            check_address(self.address)
        import logging

        cpus = (self.jobs or default_jobs()) if self.address is None else None
        with signals.held():  # Ray's threads too: Ctrl-C for the main thread only
            ray.init(address=self.address, num_cpus=cpus, include_dashboard=False,
                     logging_level=logging.WARNING, log_to_driver=False)  # fmt: skip
        pending: list[Any] = []
        try:
            task = ray.remote(num_cpus=1, max_retries=0)(_ray_call)
            fn_ref = ray.put(fn)
            queue = deque(enumerate(items))
            limit = self.jobs or len(queue)
            while queue or pending:
                while queue and len(pending) < limit:
                    i, item = queue.popleft()
                    pending.append(task.remote(fn_ref, i, item))
                done, pending = ray.wait(pending, num_returns=1)
                yield ray.get(done[0])
        finally:
            with signals.held():
                for ref in pending:
                    ray.cancel(ref, force=True)
                ray.shutdown()


def make_backend(name: str, jobs: int = 0, address: str | None = None) -> Backend:
    if name == "local":
        if address is not None:
            raise MarkerServoError("--address is for --backend ray; drop it or add --backend ray")
        return LocalBackend(jobs)
    if name == "ray":
        _ray()  # not installed: one line before anything runs
        if address is not None:
            check_address(address)
        return RayBackend(address, jobs)
    raise MarkerServoError(f"--backend {name}: choose local or ray")


def run_ordered(
    backend: Backend, fn: Callable[[T], R], items: Sequence[T],
    progress: Callable[[int, int], None] | None = None,
) -> list[R]:  # fmt: skip
    """Every result, in the order of ``items``; ``progress(done, total)`` after each."""
    out: dict[int, R] = {}
    for i, r in backend.run(fn, items):
        out[i] = r
        if progress is not None:
            progress(len(out), len(items))
    return [out[i] for i in range(len(items))]
