"""PPO with mirrored transitions stays bounded when the policy is not (yet) symmetric."""

from __future__ import annotations

import math

import torch
from homie_robot.loco.profile import load_policy_profile
from homie_train_loco.config import NetConfig, PPOConfig, SymmetryConfig
from homie_train_loco.networks import ActorCritic
from homie_train_loco.ppo import PPO, Mirrors, Storage, log_prob


def asymmetric_setup(seed: int = 0) -> tuple[PPO, Storage, torch.Generator]:
    prof = load_policy_profile("homie_g1")
    obs_size, frame = prof.history * prof.frame_size, prof.frame_size
    ac = ActorCritic(obs_size, frame, frame + 3, len(prof.actions), NetConfig(actor=(64,), critic=(64,), estimator=(64,)),
                     init_std=0.1)
    roll = [i for i, n in enumerate(prof.actions) if "hip_roll" in n]
    with torch.no_grad():
        ac.actor[-1].bias[roll] = 5.0  # both hips rolled the same way: its mirror rolls them the other way
    ppo = PPO(ac, PPOConfig(epochs=2, minibatches=2, lr=1e-3), SymmetryConfig(), Mirrors.for_profile(prof))
    t, n = 4, 64
    g = torch.Generator().manual_seed(seed)
    st = Storage(t, n, obs_size, frame + 3, len(prof.actions), frame, torch.device("cpu"))
    for x in (st.obs, st.critic, st.next_frame):
        x.normal_(generator=g)
    with torch.no_grad():
        for i in range(t):  # actions sampled from the policy itself, as collection does
            mean, _ = ac.act_mean(st.obs[i])
            st.actions[i] = mean + ac.log_std.exp() * torch.randn(mean.shape, generator=g)
            st.mean[i], st.logp[i] = mean, log_prob(mean, ac.log_std, st.actions[i])
            st.values[i] = ac.value(st.critic[i])
    st.rewards.normal_(generator=g)
    st.gae(torch.zeros(n), 0.99, 0.95)
    return ppo, st, g


def test_the_policy_is_asymmetric_enough_to_matter():
    ppo, st, _ = asymmetric_setup()
    obs, act = st.obs[0], st.actions[0]
    m_mean, _ = ppo.ac.act_mean(ppo.m.obs(obs))
    tail = log_prob(m_mean, ppo.ac.log_std, ppo.m.action(act)) - st.logp[0]
    assert float(tail.max()) < -1000  # each mirrored action is far out in the policy's tail


def test_update_on_mirrored_transitions_of_an_asymmetric_policy_stays_finite():
    ppo, st, g = asymmetric_setup()
    stats = ppo.update(st, g)
    assert all(math.isfinite(v) for v in stats.values()), stats
    assert abs(stats["surrogate"]) < 10, stats
    assert all(torch.isfinite(p).all() for p in ppo.ac.parameters())
