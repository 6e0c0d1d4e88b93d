"""One glove channel: raw reading -> normalized t -> joint angle, monotone and non-linear.

docs/devices.md §4.3: t = clamp((r − r_open)/(r_close − r_open), 0, 1), then
θ = θ_range · (e^{κt} − 1)/(e^{κ} − 1). κ bends the curve (the Hall sensor's reading
grows roughly exponentially as the magnet nears); κ → 0 is linear. Either sign of
r_close − r_open works, so a sensor mounted the other way round needs no code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DEFAULT_KAPPA = 1.5
_LINEAR = 1e-6


def fraction_from_t(t: np.ndarray | float, kappa: float) -> np.ndarray:
    """θ/θ_range from the normalized reading t (both in [0, 1])."""
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    if abs(kappa) < _LINEAR:
        return t
    return np.expm1(kappa * t) / math.expm1(kappa)


def fractions_from_t(t: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    """`fraction_from_t` per channel, each with its own κ (vectorized: the sender calls it per tick)."""
    t = np.clip(t, 0.0, 1.0)
    kappa = np.asarray(kappa, dtype=np.float64)
    linear = np.abs(kappa) < _LINEAR
    k = np.where(linear, 1.0, kappa)
    return np.where(linear, t, np.expm1(k * t) / np.expm1(k))


def t_from_fraction(f: np.ndarray | float, kappa: float) -> np.ndarray:
    """The inverse: the normalized reading at which the joint is at θ/θ_range = f."""
    f = np.clip(np.asarray(f, dtype=np.float64), 0.0, 1.0)
    if abs(kappa) < _LINEAR:
        return f
    return np.log1p(f * math.expm1(kappa)) / kappa


def fit_kappa(t_mid: float, fraction_mid: float, lo: float = -20.0, hi: float = 20.0) -> float:
    """κ from one intermediate pose: the reading t_mid seen with the joint at fraction_mid."""
    if not (0.0 < t_mid < 1.0 and 0.0 < fraction_mid < 1.0):
        raise ValueError("the intermediate pose must lie strictly between open and closed")
    for _ in range(80):  # fraction_from_t(t_mid, κ) falls as κ grows: bisect
        mid = 0.5 * (lo + hi)
        if float(fraction_from_t(t_mid, mid)) > fraction_mid:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class ChannelCurve:
    r_open: float
    r_close: float
    range_rad: float
    kappa: float = DEFAULT_KAPPA

    def t(self, r: np.ndarray | float) -> np.ndarray:
        return np.clip((np.asarray(r, dtype=np.float64) - self.r_open) / (self.r_close - self.r_open), 0.0, 1.0)

    def fraction(self, r: np.ndarray | float) -> np.ndarray:
        return fraction_from_t(self.t(r), self.kappa)

    def angle(self, r: np.ndarray | float) -> np.ndarray:
        return self.range_rad * self.fraction(r)
