"""A fixed-rate loop on an absolute schedule that counts its overruns.

Sleeping a fixed period drifts by the work time; scheduling against absolute deadlines
does not. A tick that starts more than one period late is an overrun: it is counted and
the schedule restarts from now, so a stall never causes a burst of catch-up ticks.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass


@dataclass
class RateStats:
    ticks: int = 0
    overruns: int = 0
    max_late_ns: int = 0


class RateLoop:
    def __init__(self, hz: float, stop: threading.Event | None = None) -> None:
        if not hz > 0:
            raise ValueError(f"rate must be positive, got {hz}")
        self.period_ns = int(round(1e9 / hz))
        self.stop = stop or threading.Event()
        self.stats = RateStats()
        self.late_ns = 0  # how late the latest tick started against its schedule
        self._next_ns: int | None = None

    @property
    def hz(self) -> float:
        return 1e9 / self.period_ns

    @property
    def next_ns(self) -> int | None:
        """When the next tick is due (time.monotonic_ns); None before the first."""
        return self._next_ns

    def wait(self) -> bool:
        """Sleep until the next tick; False once the stop event is set."""
        now = time.monotonic_ns()
        if self._next_ns is None:
            self._next_ns = now
        late = now - self._next_ns
        if late > self.period_ns:
            self.stats.overruns += 1
            self.stats.max_late_ns = max(self.stats.max_late_ns, late)
            self._next_ns = now
        elif late < 0:
            if self.stop.wait(-late / 1e9):
                return False
        self.late_ns = max(0, time.monotonic_ns() - self._next_ns)
        self._next_ns += self.period_ns
        self.stats.ticks += 1
        return not self.stop.is_set()


class RateMeter:
    """Events per second over a sliding window, for status displays."""

    def __init__(self, window_s: float = 1.0) -> None:
        self.window_ns = int(window_s * 1e9)
        self._times: list[int] = []

    def tick(self, now_ns: int | None = None) -> None:
        self._times.append(time.monotonic_ns() if now_ns is None else now_ns)

    def rate(self, now_ns: int | None = None) -> float:
        now = time.monotonic_ns() if now_ns is None else now_ns
        cutoff = now - self.window_ns
        i = 0
        while i < len(self._times) and self._times[i] < cutoff:
            i += 1
        del self._times[:i]
        if len(self._times) < 2:
            return 0.0
        span = max(now - self._times[0], 1)
        return (len(self._times) - 1) * 1e9 / span
