"""The upper-body curriculum sampler against its analytic distribution (Kolmogorov-Smirnov)."""

from __future__ import annotations

import numpy as np
import pytest
from homie_train_loco.config import CurriculumConfig
from homie_train_loco.curriculum import (
    UpperBodyCurriculum,
    fraction_cdf,
    sample_fraction,
)

N = 20_000
KS_CRIT = 1.63 / np.sqrt(N)  # α = 0.01


def ks(samples: np.ndarray, cdf) -> float:
    x = np.sort(samples)
    f = cdf(x)
    i = np.arange(1, len(x) + 1)
    return float(max((i / len(x) - f).max(), (f - (i - 1) / len(x)).max()))


@pytest.mark.parametrize("ratio", [0.0, 0.3, 0.7, 1.0])
def test_sampler_matches_analytic_cdf(ratio):
    s = sample_fraction(np.random.default_rng(int(ratio * 10)), ratio, (N,))
    assert s.min() >= 0 and s.max() <= 1
    assert ks(s, lambda x: fraction_cdf(x, ratio)) < KS_CRIT


@pytest.mark.parametrize("ratio,wrong", [(0.3, 0.4), (0.7, 0.6), (1.0, 0.9)])
def test_ks_tells_neighbouring_ratios_apart(ratio, wrong):
    """The test has teeth: samples at one ratio fail against the CDF of a nearby one."""
    s = sample_fraction(np.random.default_rng(5), ratio, (N,))
    assert ks(s, lambda x: fraction_cdf(x, wrong)) > KS_CRIT


def test_cdf_is_a_distribution():
    x = np.linspace(0, 1, 101)
    for r in (0.0, 0.5, 1.0):
        f = fraction_cdf(x, r)
        assert abs(f[0]) < 1e-6 and abs(f[-1] - 1) < 1e-3 and np.all(np.diff(f) >= -1e-9)


def curriculum(enabled=True, ratio=0.0):
    d = np.zeros(3)
    return UpperBodyCurriculum(CurriculumConfig(enabled=enabled, initial_ratio=ratio), d, d - 1, d + 1, 4, 50)


def test_ratio_rises_by_step_only_past_threshold_and_stops_at_one():
    c = curriculum()
    assert not c.update_ratio(0.79) and c.ratio == 0.0
    assert c.update_ratio(0.81) and c.ratio == pytest.approx(0.05)
    for _ in range(40):
        c.update_ratio(0.9)
    assert c.ratio == 1.0


def test_disabled_curriculum_is_the_full_range_from_the_start():
    c = curriculum(enabled=False)
    assert c.ratio == 1.0 and not c.update_ratio(0.99)


def test_targets_move_linearly_to_each_new_goal():
    c = curriculum(ratio=1.0)
    rng = np.random.default_rng(0)
    c.reset(np.arange(4), rng)
    goal = c.goal.copy()
    mid = [c.step(rng) for _ in range(25)][-1]
    np.testing.assert_allclose(mid, 0.5 * goal)
    for _ in range(25):
        last = c.step(rng)
    np.testing.assert_allclose(c.start, goal)  # arrived, and a new goal was drawn
    np.testing.assert_allclose(last, goal)
