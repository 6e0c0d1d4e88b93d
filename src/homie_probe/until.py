"""How long a probe listens: for a duration, or until it has `count` samples (within the duration)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


def listen_until(stop: threading.Event, duration_s: float, count: int | None, have: Callable[[], int]) -> float:
    """Wait until `stop`, `duration_s` or `have() >= count`; returns the seconds waited."""
    t0 = time.monotonic()
    deadline = t0 + duration_s
    while not stop.is_set():
        left = deadline - time.monotonic()
        if left <= 0 or (count is not None and have() >= count):
            break
        stop.wait(min(0.02, left))
    return time.monotonic() - t0
