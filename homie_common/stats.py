"""Cheap rolling latency statistics, kept on in normal use.

Appending is O(1) into a preallocated ring; percentiles are computed only when asked
(once per second by the robot), so the receive path pays one array store per packet.
"""

from __future__ import annotations

import numpy as np


class LatencyWindow:
    """Latencies (ns) of the last `window_ns` of samples, up to `capacity` of them."""

    def __init__(self, window_ns: int = 1_000_000_000, capacity: int = 4096) -> None:
        self.window_ns = window_ns
        self._lat = np.zeros(capacity, dtype=np.int64)
        self._at = np.zeros(capacity, dtype=np.int64)
        self._n = 0

    def add(self, at_ns: int, latency_ns: int) -> None:
        i = self._n % len(self._lat)
        self._lat[i] = latency_ns
        self._at[i] = at_ns
        self._n += 1

    def summary(self, now_ns: int) -> dict[str, int]:
        """{n, p50_ns, p99_ns, max_ns} over the window ending at `now_ns`; n = 0 if empty."""
        filled = min(self._n, len(self._lat))
        recent = self._lat[:filled][self._at[:filled] >= now_ns - self.window_ns]
        if recent.size == 0:
            return {"n": 0}
        p50, p99 = np.percentile(recent, [50, 99])
        return {"n": int(recent.size), "p50_ns": int(p50), "p99_ns": int(p99), "max_ns": int(recent.max())}
