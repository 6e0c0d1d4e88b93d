"""Smooth motions the robot makes on its own: the engage ramp and the way home."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def min_jerk(tau: float) -> float:
    """Minimum-jerk blend 0 -> 1 over tau in [0, 1]: zero velocity and acceleration at both ends."""
    t = min(max(tau, 0.0), 1.0)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


@dataclass
class Blend:
    """From `start` toward a (possibly moving) goal over `duration_ns`, minimum jerk."""

    start: np.ndarray
    t0_ns: int
    duration_ns: int

    def at(self, now_ns: int, goal: np.ndarray) -> np.ndarray:
        s = min_jerk((now_ns - self.t0_ns) / self.duration_ns)
        return self.start + s * (goal - self.start)

    def done(self, now_ns: int) -> bool:
        return now_ns - self.t0_ns >= self.duration_ns
