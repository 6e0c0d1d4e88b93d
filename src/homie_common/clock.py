"""The clock offset between a sender and the robot, from the robot's own echoes.

A state message echoes the last accepted packet's send time (sender's clock) and its
receive time (robot's), and is itself stamped by the robot and timed on arrival here:
an NTP exchange. Half the difference of the two one-way legs is the offset (robot clock
minus ours), exact when the path is symmetric; the median over many echoes is robust
to the one that waited in a queue.
"""

from __future__ import annotations

from collections import deque

import numpy as np


def ntp_offset(t_send, t_recv, t_state, t_arrive):
    """Robot clock minus ours, per echo (scalars or numpy arrays, any one unit)."""
    return ((t_recv - t_send) + (t_state - t_arrive)) / 2


class OffsetEstimator:
    """Median of the last `window` per-echo offsets (ns), recomputed every `refresh` echoes:
    clocks drift by microseconds per second, and the median is the costly part."""

    def __init__(self, window: int = 250, refresh: int = 10) -> None:
        self._offsets: deque[float] = deque(maxlen=window)
        self._refresh = refresh
        self._added = 0
        self._median = 0.0

    def add(self, t_send: int, t_recv: int, t_state: int, t_arrive: int) -> None:
        self._offsets.append(ntp_offset(t_send, t_recv, t_state, t_arrive))
        self._added += 1
        if self._added <= self._refresh or self._added % self._refresh == 0:
            self._median = float(np.median(self._offsets))

    def __len__(self) -> int:
        return len(self._offsets)

    @property
    def offset_ns(self) -> float:
        return self._median
