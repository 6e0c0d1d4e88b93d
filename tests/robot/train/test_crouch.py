"""Crouched starts: each crouch meets its height with flat soles, and a share of the starts get one."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from homie_train_loco.config import TrainConfig
from homie_train_loco.crouch import sole_pitch
from homie_train_loco.env import VecEnv
from homie_train_loco.sim import soles_world


def make_env(n: int = 16, fraction: float = 1.0, height: tuple[float, float] = (0.24, 0.74),
             squat_fraction: float = 1.0) -> VecEnv:
    cfg = TrainConfig()
    cfg.env.num_envs = n
    cfg.randomization.enabled = False
    cfg.env.squat_fraction, cfg.env.stand_fraction, cfg.env.height = squat_fraction, 0.0, height
    cfg.env.crouch_start_fraction = fraction
    return VecEnv(cfg, np.random.default_rng(3))


@pytest.fixture(scope="module")
def table():
    env = make_env(n=1, fraction=0.0)
    yield env.crouch
    env.close()


def test_blends_go_from_standing_to_the_deep_squat_and_get_lower(table):
    assert np.all(np.diff(table.height) < 0)
    assert table.height[0] == pytest.approx(0.77, abs=0.02)  # the default pose stands a little above 0.74
    assert table.height[-1] == pytest.approx(0.28, abs=0.02)  # where HOMIE's checkpoint holds this pose
    q = table.pose(np.array([0.74, 0.28]))
    assert np.all(q[1] == pytest.approx(table.q_deep, abs=0.05))
    assert sole_pitch(q)[1] > 0.2  # the pelvis leans forward as the knees fold


def test_heights_out_of_range_take_the_nearest_crouch(table):
    q = table.pose(np.array([0.05, 2.0]))
    assert np.all(q[0] == pytest.approx(table.q_deep))
    assert np.all(q[1] == pytest.approx(table.q_stand))


@pytest.mark.parametrize("height", [0.3, 0.45, 0.6])
def test_a_crouched_start_meets_its_command_with_both_soles_flat_on_the_floor(height):
    env = make_env(fraction=1.0, height=(height, height))
    qpos = env.qpos()
    feet = np.zeros((env.n, env.model.nsensordata))
    d = mujoco.MjData(env.model)
    for i in range(env.n):
        d.qpos[:] = qpos[i]
        mujoco.mj_forward(env.model, d)
        feet[i] = d.sensordata
    corners = soles_world(feet, env.lay)
    assert corners[..., 2].min(axis=(1, 2)) == pytest.approx(np.full(env.n, 0.005), abs=0.01)  # just above the floor
    assert np.ptp(corners[..., 2], axis=2).max() < 0.03  # flat within the joints' noise
    foot_z = feet[:, env.lay.sens_feet_pos].reshape(env.n, 2, 3)[:, :, 2].mean(axis=1)
    measured = qpos[:, 2] - foot_z + env.policy.height_offset
    assert measured == pytest.approx(np.full(env.n, height), abs=0.03)
    env.close()


def test_the_deep_squat_held_at_its_pose_stays_up():
    """The template is a pose a G1 can hold: PD on its angles keeps it low for a second."""
    env = make_env(fraction=1.0, height=(0.3, 0.3))
    q = env.crouch.pose(np.full(env.n, 0.3))
    legs = list(env.lay.leg_idx)
    action = np.zeros((env.n, env.n_act))
    for c, j in enumerate(env.crouch.joints):
        action[:, legs.index(j)] = (q[:, c] - env.q_default[j]) / env.policy.action_scale
    for _ in range(50):
        r = env.step(action)
        assert not (r.done & ~r.timeout).any()
    assert r.terms["track_height"].mean() > 0.85  # within about 4 cm of 0.3 m
    env.close()


def knees(env: VecEnv) -> np.ndarray:
    return env.qpos()[:, env.lay.joint_qadr[env.knee_idx]].mean(axis=1)


def test_crouched_starts_squat_and_the_other_starts_keep_their_commands():
    env = make_env(n=64, fraction=0.5, height=(0.3, 0.4), squat_fraction=0.0)  # every draw walks
    crouched = knees(env) > 1.8
    assert 10 < crouched.sum() < 54
    assert np.all(env.command[crouched, :3] == 0)
    assert np.all((env.command[crouched, 3] >= 0.3) & (env.command[crouched, 3] <= 0.4))
    assert np.all(np.abs(env.command[~crouched, :3]).sum(axis=1) > 0)  # still walking
    assert np.all(knees(env)[~crouched] < 0.5)  # from the default pose (knee 0.3)
    env.close()


def test_the_fraction_is_a_share_and_zero_starts_every_episode_standing():
    half = make_env(n=200, fraction=0.5, height=(0.3, 0.3))
    crouched = (knees(half) > 1.8).mean()
    assert 0.35 < crouched < 0.65, crouched
    off = make_env(n=64, fraction=0.0, height=(0.3, 0.3))
    assert np.all(knees(off) < 0.5)
    for e in (half, off):
        e.close()
