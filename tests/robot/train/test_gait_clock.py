"""The gait clock: a profile that extends another, the clock in the frame, its mirror, its
reward, and a warm start from a run without it that acts exactly as that run did."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
import torch
from homie_robot.loco.observation import POLICY_DT, ObservationBuilder, build_frame, gait_phase
from homie_robot.loco.profile import _shipped_text, load_policy_profile, resolved_text
from homie_train_loco.config import NetConfig
from homie_train_loco.networks import ActorCritic
from homie_train_loco.rewards import gait_contact
from homie_train_loco.symmetry import frame_mirror
from homie_train_loco.warm import grown_optimizer, load_grown, moved_columns


@pytest.fixture(scope="module")
def gait():
    return load_policy_profile("homie_g1_gait")


@pytest.fixture(scope="module")
def squat():
    return load_policy_profile("homie_g1_squat")


def test_the_gait_profile_is_the_squat_one_plus_a_clock(gait, squat):
    assert gait.name == "homie_g1_gait" and gait.gait_period_s == 0.8 and squat.gait_period_s == 0.0
    assert gait.frame_size == squat.frame_size + 2
    assert gait.joints == squat.joints and gait.actions == squat.actions
    np.testing.assert_array_equal(gait.squat_reference.offsets, squat.squat_reference.offsets)
    text = resolved_text(_shipped_text("homie_g1_gait"), "homie_g1_gait")  # what an export writes
    raw = tomllib.loads(text)
    assert "extends" not in raw and raw["name"] == "homie_g1_gait" and raw["gait_period_s"] == 0.8
    assert raw["history"] == 6 and "squat_reference" in raw


def test_an_extending_profile_keeps_what_it_does_not_set(tmp_path, squat):
    p = tmp_path / "x.toml"
    p.write_text('# mine\nextends = "homie_g1_squat"\ngait_period_s = 0.5\nhistory = 4\n')
    x = load_policy_profile(p)
    assert (x.name, x.gait_period_s, x.history, x.action_scale) == ("homie_g1_squat", 0.5, 4, squat.action_scale)


def test_an_extending_profile_may_not_set_tables(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text('extends = "homie_g1_squat"\nname = "x"\n[scales]\nang_vel = 1.0\n')
    with pytest.raises(ValueError, match="top-level keys only"):
        load_policy_profile(p)


def test_the_clock_ends_each_frame_and_runs_from_the_reset(gait, squat):
    names = list(gait.joints) + ["waist_roll_joint", "waist_pitch_joint"]
    obs = ObservationBuilder(gait, names)
    args = (np.zeros(4), np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(len(names)), np.zeros(len(names)))
    steps = round(0.2 / POLICY_DT)  # a quarter of the 0.8 s period
    for _ in range(steps + 1):
        out = obs.build(*args)
    np.testing.assert_allclose(out[0, -2:], [1.0, 0.0], atol=1e-6)  # sin, cos a quarter period on
    obs.reset()
    np.testing.assert_allclose(obs.build(*args)[0, -2:], [0.0, 1.0], atol=1e-6)
    plain = build_frame(squat, *(np.zeros(k) for k in (4, 3, 3, 27, 27, 12)), steps=17)
    assert plain.shape == (squat.frame_size,)  # a profile without a clock ignores the count


def test_the_mirror_moves_the_clock_half_a_period(gait):
    m = frame_mirror(gait)
    zeros = [np.zeros(k) for k in (4, 3, 3, 27, 27, 12)]
    for step in (0, 7, 23):
        f, later = build_frame(gait, *zeros, steps=step), build_frame(gait, *zeros, steps=step + 20)  # 0.4 s on
        np.testing.assert_allclose(m(f)[-2:], later[-2:], atol=1e-9)


def test_gait_contact_counts_the_feet_that_keep_to_the_clock():
    phase = np.array([0.1, 0.1, 0.1, 0.7, 0.52])
    contact = np.array([[True, False], [True, True], [False, True], [False, True], [True, True]])
    # 0.1: left stands, right swings; 0.7: left swings, right stands; 0.52: both stand (double support)
    np.testing.assert_array_equal(gait_contact(phase, contact, 0.55), [2, 1, 0, 2, 2])
    np.testing.assert_array_equal(gait_contact(None, contact, 0.55), 0)
    assert gait_phase(load_policy_profile("homie_g1_gait"), 40) == pytest.approx(0.0)  # 0.8 s: one stride


def test_moved_columns_grow_every_frame_at_its_end():
    np.testing.assert_array_equal(moved_columns(4, 6, 2, 3), [0, 1, 3, 4])
    np.testing.assert_array_equal(moved_columns(5, 6, 1, 3), [0, 1, 3, 4, 5])  # a frame, then a tail of 3
    with pytest.raises(ValueError):
        moved_columns(5, 8, 2, 4)


def test_a_warm_start_acts_as_the_run_it_came_from_whatever_the_clock(gait, squat):
    torch.manual_seed(0)
    net = NetConfig(actor=[32, 32], critic=[32, 32], estimator=[32], latent=8)
    old = ActorCritic(squat.obs_size, squat.frame_size, squat.frame_size + 3, 12, net, 1.0)
    new = ActorCritic(gait.obs_size, gait.frame_size, gait.frame_size + 3, 12, net, 1.0)
    widened = load_grown(new, old.state_dict(), gait.history)
    assert set(widened) == {"estimator.net.0.weight", "estimator.target.0.weight", "actor.0.weight",
                            "critic.0.weight"}
    frames = torch.randn(5, squat.history, squat.frame_size)
    clock = torch.randn(5, gait.history, 2)
    hist_old = frames.reshape(5, -1)
    hist_new = torch.cat([frames, clock], dim=2).reshape(5, -1)
    with torch.no_grad():
        torch.testing.assert_close(new.act_mean(hist_new)[0], old.act_mean(hist_old)[0])
        crit_old = torch.randn(5, squat.frame_size + 3)
        crit_new = torch.cat([crit_old[:, :squat.frame_size], clock[:, -1], crit_old[:, squat.frame_size:]], 1)
        torch.testing.assert_close(new.value(crit_new), old.value(crit_old))
    # the optimizer's moments grow the same way, zero for the new columns
    opt_old = torch.optim.Adam(old.policy_parameters(), lr=1e-3)
    old.act_mean(hist_old)[0].sum().backward()
    opt_old.step()
    opt_new = torch.optim.Adam(new.policy_parameters(), lr=1e-3)
    names = {id(p): n for n, p in new.named_parameters()}
    grown_optimizer(opt_new, opt_old.state_dict(), [names[id(p)] for p in opt_new.param_groups[0]["params"]],
                    gait.history, gait.frame_size)
    first = opt_new.state[new.actor[0].weight]["exp_avg_sq"]
    assert first.shape == new.actor[0].weight.shape and torch.all(first[:, 76:78] == 0)
    torch.testing.assert_close(first[:, :76], opt_old.state[old.actor[0].weight]["exp_avg_sq"][:, :76])
