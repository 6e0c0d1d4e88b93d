"""Wait budgets that grow on a slow or loaded machine, and one poll-until helper that uses them.

Tests never assert how fast something happens (the figures are in bench/); they only wait
for it to happen, and give up after a budget. A budget tuned on a quiet developer machine
is too short on a shared 2-core runner, so every wait multiplies its nominal seconds by

    time_scale() = HOMIE_TEST_TIME_SCALE (default 1) x clamp(machine factor, 1, 10)

The machine factor is measured once per test process: a short pure-Python loop (about
20 ms on the reference machine, an AMD EPYC core with nothing else running), timed five
times; the median over the reference time. A slower CPU or one shared with other work
takes longer, so the factor grows; a faster one is clamped to 1, so budgets never shrink
below what the tests were tuned with. HOMIE_TEST_TIME_SCALE is taken as given (any
positive number): raise it on a machine known to be slow, or set it below 1 to make a
hanging test give up sooner while debugging.
"""

from __future__ import annotations

import functools
import os
import statistics
import time
from collections.abc import Callable
from typing import TypeVar

ENV = "HOMIE_TEST_TIME_SCALE"
CALIBRATION_N = 200_000
REFERENCE_S = 0.018  # best of 15 runs of _spin(CALIBRATION_N) on the reference machine
MAX_FACTOR = 10.0

T = TypeVar("T")


def _spin(n: int) -> int:
    x = 0
    for i in range(n):
        x = (x * 31 + i) % 1_000_003
    return x


@functools.cache
def machine_factor() -> float:
    """How much slower than the reference this machine runs right now, within [1, 10]."""
    runs = []
    for _ in range(5):
        t = time.perf_counter()
        _spin(CALIBRATION_N)
        runs.append(time.perf_counter() - t)
    return min(max(statistics.median(runs) / REFERENCE_S, 1.0), MAX_FACTOR)


def env_scale() -> float:
    raw = os.environ.get(ENV, "").strip()
    if not raw:
        return 1.0
    try:
        value = float(raw)
    except ValueError:
        raise ValueError(f"{ENV}={raw!r}: want a positive number") from None
    if not value > 0:
        raise ValueError(f"{ENV}={raw!r}: want a positive number")
    return value


@functools.cache
def time_scale() -> float:
    return env_scale() * machine_factor()


def scaled(seconds: float) -> float:
    """`seconds` of waiting as tuned on the reference machine, for this machine."""
    return seconds * time_scale()


def wait_until(cond: Callable[[], T], timeout: float, step: float = 0.01) -> T | None:
    """Poll `cond` until it returns something truthy (returned) or `scaled(timeout)` passes (None)."""
    end = time.monotonic() + scaled(timeout)
    while True:
        value = cond()
        if value:
            return value
        if time.monotonic() >= end:
            return None
        time.sleep(step)
