"""The training-env survival probe: a standing policy survives, a flailing one falls, and the ratio is held."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from homie_robot import loco
from homie_train_loco.config import load_config
from homie_train_loco.survival import DEFAULT_CONFIG, main, plain_env_config, survival

PUBLISHED = Path(loco.__file__).parent / "checkpoints" / "homie_mj_g1" / "policy.npz"


def short_config():
    cfg = load_config(DEFAULT_CONFIG)
    cfg.env.episode_s = 3.0
    return cfg


def flail_weights(path: Path) -> None:
    """Every leg action at +4 (a knee-deep fold with the hips thrown back): no robot stands that.

    A `him` network whose actor's last layer has zero weights and a bias of 4."""
    rng = np.random.default_rng(0)
    layers = {"estimator.net.0": (35, 456), "actor.0": (16, 76 + 35), "actor.2": (12, 16)}
    arrays = {}
    for name, shape in layers.items():
        arrays[f"{name}.weight"] = (0.01 * rng.standard_normal(shape)).astype(np.float32)
        arrays[f"{name}.bias"] = np.zeros(shape[0], np.float32)
    arrays["actor.2.weight"][:] = 0.0
    arrays["actor.2.bias"][:] = 4.0
    np.savez(path, **arrays)


def test_the_published_policy_stands_through_short_episodes_with_the_arms_at_rest():
    s = survival(PUBLISHED, short_config(), ratio=0.0, episodes=8)
    assert s.survived == 8 and s.falls == []


def test_a_flailing_policy_falls_and_each_fall_is_timed(tmp_path):
    path = tmp_path / "flail.npz"
    flail_weights(path)
    s = survival(path, short_config(), ratio=0.0, episodes=8)
    assert s.survived == 0 and len(s.falls) == 8
    assert all(0.0 < t < 3.0 and len(cmd) == 4 for t, cmd in s.falls)


@pytest.mark.parametrize("ratio", [0.0, 0.9, 1.0])
def test_the_config_holds_the_ratio_and_switches_randomness_off(ratio):
    cfg = plain_env_config(short_config(), ratio, 16)
    assert cfg.env.num_envs == 16 and cfg.env.crouch_start_fraction == 0.0 and not cfg.randomization.enabled
    from homie_train_loco.curriculum import UpperBodyCurriculum

    c = UpperBodyCurriculum(cfg.curriculum, np.zeros(3), -np.ones(3), np.ones(3), 4, 50)
    assert c.ratio == ratio and not c.update_ratio(1.0)


def test_the_command_line_refuses_a_missing_policy_and_bad_ratios(tmp_path, capsys):
    assert main(["--policy", str(tmp_path / "nope.npz")]) == 2
    assert main(["--policy", str(PUBLISHED), "--ratios", "1.5"]) == 2
    assert "ratio" in capsys.readouterr().err
