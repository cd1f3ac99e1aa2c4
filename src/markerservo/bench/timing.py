"""Timing that holds on a shared, noisy machine: stages measured side by side.

A stage timed in its own block meets a different machine (another process, a warm or cold
cache) than the stage timed a second later, and their ratio carries that difference. Here
every repetition runs every stage once, in an order that rotates from one repetition to
the next, and each stage's median is taken; OpenCV's thread count is fixed first and
reported with the load average, so a ratio says what it was measured under.
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable, Mapping
from typing import Any


def fix_threads(n: int = 1) -> str:
    """Pin OpenCV to ``n`` threads; a line naming them and the machine's load average."""
    import cv2

    cv2.setNumThreads(n)
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return (f"OpenCV {cv2.__version__} on {cv2.getNumThreads()} thread(s); "
            f"{os.cpu_count()} cores, load average {load}")  # fmt: skip


def interleaved_ms(stages: Mapping[str, Callable[[], Any]], reps: int) -> dict[str, float]:
    """Median milliseconds of each stage over ``reps`` rounds; each round runs every stage
    once, starting at a different stage each round (after one warm-up call of each)."""
    if reps < 1:
        raise ValueError(f"reps must be at least 1, got {reps}")
    names = list(stages)
    for fn in stages.values():
        fn()  # caches, lazily built maps
    times: dict[str, list[float]] = {n: [] for n in names}
    for r in range(reps):
        k = r % len(names)
        for name in names[k:] + names[:k]:
            t0 = time.perf_counter()
            stages[name]()
            times[name].append(time.perf_counter() - t0)
    return {n: 1e3 * statistics.median(t) for n, t in times.items()}
