"""Cheap latency bookkeeping, kept on in normal use.

The receive path pays one array store per packet into a preallocated ring; once per
second the owner drains what arrived since the last drain, publishes the raw samples
(so a probe can pool exact percentiles over a whole run) and a summary of them.
"""

from __future__ import annotations

import numpy as np

# A latency is a difference of two clocks, one of them the sender's: any u64 the sender
# writes must fit the ring, so it is held to the int64 range (a skewed clock shows as a
# huge latency in the figures instead of an OverflowError on the receive thread).
_I64 = np.iinfo(np.int64)


class LatencyLog:
    """Latencies (ns) since the last `drain`, up to `capacity`; older ones are counted as lost."""

    def __init__(self, capacity: int = 8192) -> None:
        self._lat = np.zeros(capacity, dtype=np.int64)
        self._n = 0
        self._drained = 0
        self.overwritten = 0

    def add(self, latency_ns: int) -> None:
        self._lat[self._n % len(self._lat)] = min(max(latency_ns, _I64.min), _I64.max)
        self._n += 1

    def drain(self) -> np.ndarray:
        """Samples added since the previous drain, oldest first."""
        n, cap = self._n, len(self._lat)
        start = max(self._drained, n - cap)
        self.overwritten += start - self._drained
        idx = np.arange(start, n) % cap
        self._drained = n
        return self._lat[idx].copy()


def summarize(lat_ns: np.ndarray) -> dict[str, int]:
    """{n, p50_ns, p99_ns, max_ns}; just {n: 0} when empty."""
    if lat_ns.size == 0:
        return {"n": 0}
    p50, p99 = np.percentile(lat_ns, [50, 99])
    return {"n": int(lat_ns.size), "p50_ns": int(p50), "p99_ns": int(p99), "max_ns": int(lat_ns.max())}
