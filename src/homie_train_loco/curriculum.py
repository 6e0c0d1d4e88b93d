"""The upper-body pose curriculum: targets for waist yaw and arms, widening with a ratio.

Every `every_s` each env draws a new target per joint with `curriculum_fraction` (the
paper's truncated-exponential sampler, shared with eval-loco) and moves to it linearly
over the interval. The ratio rises by `step` whenever x-velocity tracking reaches the
threshold; with the curriculum off it is 1 from the start.
"""

from __future__ import annotations

import numpy as np
from homie_robot.loco.evaluate import curriculum_fraction

from .config import CurriculumConfig


def sample_fraction(rng: np.random.Generator, ratio: float, shape: tuple[int, ...]) -> np.ndarray:
    """ρ = curriculum_fraction(u, r) * U(0, 1): the fraction of the way to a joint limit."""
    return curriculum_fraction(rng.random(shape), ratio) * rng.random(shape)


def fraction_cdf(x: np.ndarray, ratio: float) -> np.ndarray:
    """Analytic CDF of `sample_fraction`: ρ = E V with E truncated-exponential, V uniform.

    P(EV <= x) = ∫ p(e) min(1, x/e) de = F_E(x) + x ∫_x^1 p(e)/e de, evaluated numerically
    (an exponential integral; no scipy here), for the Kolmogorov-Smirnov test.
    """
    lam = 20.0 * (1.0 - 0.99 * ratio)
    z = 1.0 - np.exp(-lam)
    # With u = ln e the integrand p(e)/e de becomes p(e) du: smooth, so a log grid is exact enough.
    u = np.linspace(np.log(1e-12), 0.0, 200_001)
    pdf = lam * np.exp(-lam * np.exp(u)) / z
    seg = 0.5 * (pdf[1:] + pdf[:-1]) * np.diff(u)
    tail = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])  # tail[i] = ∫_{u_i}^0 p du
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    cdf_e = (1.0 - np.exp(-lam * x)) / z
    return cdf_e + x * np.interp(np.log(np.maximum(x, 1e-12)), u, tail)


class UpperBodyCurriculum:
    """Per-env interpolated targets for the curriculum joints (waist yaw + 14 arm joints)."""

    def __init__(self, cfg: CurriculumConfig, default: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 num_envs: int, steps_per_interval: int) -> None:
        self.cfg = cfg
        self.default, self.lower, self.upper = default, lower, upper
        self.ratio = cfg.initial_ratio if cfg.enabled else 1.0
        self.period = steps_per_interval
        self.start = np.tile(default, (num_envs, 1))
        self.goal = self.start.copy()
        self.phase = np.zeros(num_envs, dtype=np.int64)

    def draw(self, rng: np.random.Generator, count: int) -> np.ndarray:
        n = len(self.default)
        rho = sample_fraction(rng, self.ratio, (count, n))
        limit = np.where(rng.random((count, n)) < 0.5, self.lower, self.upper)
        return self.default + rho * (limit - self.default)

    def reset(self, envs: np.ndarray, rng: np.random.Generator) -> None:
        self.start[envs] = self.default
        self.goal[envs] = self.draw(rng, len(envs))
        self.phase[envs] = 0

    def step(self, rng: np.random.Generator) -> np.ndarray:
        """Advance one policy step; returns the current targets [num_envs, n]."""
        self.phase += 1
        due = np.flatnonzero(self.phase >= self.period)
        if due.size:
            self.start[due] = self.goal[due]
            self.goal[due] = self.draw(rng, due.size)
            self.phase[due] = 0
        s = (self.phase / self.period)[:, None]
        return self.start + s * (self.goal - self.start)

    def update_ratio(self, tracking: float) -> bool:
        """Raise the ratio when x-velocity tracking (fraction of its maximum) passes the threshold."""
        if not self.cfg.enabled or self.ratio >= 1.0 or tracking < self.cfg.threshold:
            return False
        self.ratio = min(1.0, self.ratio + self.cfg.step)
        return True
