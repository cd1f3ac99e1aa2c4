"""Per-key log throttling: say an error once, then at most once per period with a count.

rclpy's ``throttle_duration_sec`` throttles per call site; a detector needs per cause
("wrong step" and "no camera info" are different problems) and a count of what was
suppressed, so this tiny pure helper keeps that state. Time is passed in (testable).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Throttle:
    """``check(key, now)`` returns the number of repeats to report, or None to stay quiet."""

    period: float = 5.0
    max_keys: int = 256  # keys are often message texts: forget the oldest beyond this
    _last: dict[str, float] = field(default_factory=dict)
    _suppressed: dict[str, int] = field(default_factory=dict)

    def check(self, key: str, now: float) -> int | None:
        last = self._last.get(key)
        if last is not None and now - last < self.period:
            self._suppressed[key] = self._suppressed.get(key, 0) + 1
            return None
        self._last.pop(key, None)
        self._last[key] = now  # re-inserted: dict order is oldest report first
        while len(self._last) > self.max_keys:
            oldest = next(iter(self._last))
            del self._last[oldest]
            self._suppressed.pop(oldest, None)
        return self._suppressed.pop(key, 0)

    def message(self, key: str, text: str, now: float) -> str | None:
        """The text to log now (with '(N more since last report)'), or None."""
        n = self.check(key, now)
        if n is None:
            return None
        return text if n == 0 else f"{text} ({n} more since the last report)"
