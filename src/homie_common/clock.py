"""The clock offset between a sender and the robot, from the robot's own echoes.

A state message echoes the last accepted packet's send time (sender's clock) and its
receive time (robot's), and is itself stamped by the robot and timed on arrival here:
an NTP exchange. Half the difference of the two one-way legs is the offset (robot clock
minus ours), exact when the path is symmetric; the median over many echoes is robust
to the one that waited in a queue.

The path is not symmetric, though: a state message is larger than a command and leaves a
busy process, so on one host the estimate came out -1.8 ms where the true offset is 0.
Two things fix that. A robot names its clock in every state (`clock_id`: a hash of the
running kernel's boot id, the same for every process on one host, so one clock); a
receiver with the same id knows the offset is exactly 0. Between hosts, each echo bounds
the offset within half its round trip (NTP's argument), so the echo with the shortest
round trip gives the tightest bound, and that bound is reported beside the estimate: a
figure that cannot tell 0.1 ms says so.
"""

from __future__ import annotations

import functools
import hashlib
from collections import deque

import numpy as np

BOOT_ID = "/proc/sys/kernel/random/boot_id"


@functools.cache
def clock_id() -> str:
    """This host's clock: the same on every process of one running kernel, "" where unknown."""
    try:
        with open(BOOT_ID, "rb") as f:
            return hashlib.sha256(b"homie-clock\n" + f.read().strip()).hexdigest()[:16]
    except OSError:
        return ""


def same_clock(robot_clock_id: str) -> bool:
    """A state stamped on this host's clock (offset exactly 0)."""
    return bool(robot_clock_id) and robot_clock_id == clock_id()


def round_trip(t_send, t_recv, t_state, t_arrive):
    """Time on the wire both ways, less what the robot held the echo (any one unit)."""
    return (t_arrive - t_send) - (t_state - t_recv)


def bounded_offset(t_send, t_recv, t_state, t_arrive) -> tuple[float, float]:
    """(offset, bound): the estimate of the echo with the shortest round trip, and half that
    round trip, within which the true offset lies whatever the asymmetry."""
    rtt = round_trip(np.asarray(t_send), np.asarray(t_recv), np.asarray(t_state), np.asarray(t_arrive))
    i = int(np.argmin(rtt))
    off = ntp_offset(np.asarray(t_send)[i], np.asarray(t_recv)[i], np.asarray(t_state)[i], np.asarray(t_arrive)[i])
    return float(off), float(rtt[i]) / 2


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
