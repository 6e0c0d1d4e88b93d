"""A fall costs the configured termination reward, after the only-positive clip; a time-out costs nothing."""

from __future__ import annotations

import numpy as np
import pytest
from homie_train_loco.config import RewardConfig, TrainConfig
from homie_train_loco.env import VecEnv
from homie_train_loco.rewards import total, with_termination


def test_a_fall_goes_below_the_clip():
    cfg = RewardConfig(termination=-5.0)
    clipped = total({"orientation": np.array([10.0, 10.0])}, cfg)  # a large penalty, clipped to 0
    out = with_termination(clipped, np.array([True, False]), cfg)
    assert out.tolist() == [-5.0, 0.0]


def test_the_papers_recipe_has_no_termination_reward():
    r = np.array([0.3, 0.0])
    assert with_termination(r, np.array([True, True]), RewardConfig()).tolist() == r.tolist()


def make_env(termination: float) -> VecEnv:
    cfg = TrainConfig()
    cfg.env.num_envs = 8
    cfg.env.episode_s = 0.6  # time-outs as well as falls within the run below
    cfg.randomization.enabled = False
    cfg.rewards.termination = termination
    return VecEnv(cfg, np.random.default_rng(5))


def test_the_env_charges_falls_and_not_time_outs():
    plain, charged = make_env(0.0), make_env(-5.0)
    rng = np.random.default_rng(0)
    falls = timeouts = 0
    try:
        for _ in range(80):
            a = rng.normal(0.0, 4.0, size=(8, len(plain.policy.actions))).astype(np.float32)  # flailing legs: falls come fast
            p, c = plain.step(a), charged.step(a)
            assert np.array_equal(p.done, c.done)  # the same physics: the reward is all that differs
            fell = p.done & ~p.timeout
            assert c.reward[fell] == pytest.approx(p.reward[fell] - 5.0)
            assert np.array_equal(c.reward[~fell], p.reward[~fell])
            falls, timeouts = falls + fell.sum(), timeouts + (p.done & p.timeout).sum()
    finally:
        plain.close()
        charged.close()
    assert falls > 0 and timeouts > 0
