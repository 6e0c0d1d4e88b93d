"""The command mix: the paper's draws stay as they were; single-axis and squatted walks when asked."""

import numpy as np
import pytest

from homie_train_loco.commands import sample_commands
from homie_train_loco.config import EnvConfig, load_config


def walks(cmd: np.ndarray) -> np.ndarray:
    return cmd[np.abs(cmd[:, :3]).sum(axis=1) > 0]


def test_the_papers_mix_moves_every_axis_at_once_at_walk_height():
    cfg = EnvConfig()
    cmd = sample_commands(np.random.default_rng(3), 20000, cfg)
    w = walks(cmd)
    assert abs(len(w) / len(cmd) - 0.5) < 0.02
    assert ((w[:, :3] != 0).sum(axis=1) == 3).all() and (w[:, 3] == cfg.walk_height).all()


def test_single_axis_walks_ask_for_one_of_vx_vy_yaw_alone():
    cfg = EnvConfig(single_axis_fraction=0.5)
    w = walks(sample_commands(np.random.default_rng(4), 40000, cfg))
    single = w[(w[:, :3] != 0).sum(axis=1) == 1]
    assert abs(len(single) / len(w) - 0.5) < 0.02
    shares = np.bincount(np.argmax(np.abs(single[:, :3]), axis=1), minlength=3) / len(single)
    assert np.allclose(shares, 1 / 3, atol=0.02)  # pure turns and pure sideways steps, not only vx
    turns = single[single[:, 2] != 0, 2]
    assert turns.min() < -0.7 and turns.max() > 0.7 and (np.abs(turns) < 0.1).any()  # a crawl too


def test_squatted_walks_take_a_height_from_their_range():
    cfg = EnvConfig(squat_walk_fraction=0.2, walk_heights=(0.5, 0.7))
    w = walks(sample_commands(np.random.default_rng(5), 40000, cfg))
    low = w[w[:, 3] != cfg.walk_height, 3]
    assert abs(len(low) / len(w) - 0.2) < 0.02 and low.min() >= 0.5 and low.max() <= 0.7


def test_a_config_extends_another_and_states_only_what_it_changes(tmp_path):
    (tmp_path / "base.toml").write_text('[env]\nnum_envs = 8\nsquat_fraction = 0.2\n[rewards]\nsigma = 0.3\n')
    (tmp_path / "child.toml").write_text('extends = "base.toml"\n[env]\nnum_envs = 4\n')
    cfg = load_config(tmp_path / "child.toml")
    assert (cfg.env.num_envs, cfg.env.squat_fraction, cfg.rewards.sigma) == (4, 0.2, 0.3)
    shipped = load_config("g1_cmd")
    assert shipped.env.single_axis_fraction == 0.5 and shipped.ppo.epochs == load_config("g1").ppo.epochs
    (tmp_path / "loop.toml").write_text('extends = "loop.toml"\n')
    with pytest.raises(ValueError, match="extends itself"):
        load_config(tmp_path / "loop.toml")
