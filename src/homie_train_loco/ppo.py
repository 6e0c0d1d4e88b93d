"""PPO with HOMIE's symmetry: mirrored transitions in the batch and two symmetry losses.

Fused: each minibatch holds B samples and, right after them, their B mirrors, so one
forward pass over 2B rows gives π(o), π(Mo), V(s), V(Ms); the symmetry losses
MSE(π(Mo), Mπ(o)) and MSE(V(Ms), V(s)) then cost no extra network evaluations.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from homie_robot.loco.profile import PolicyProfile

from .config import EstimatorConfig, PPOConfig, SymmetryConfig
from .networks import ActorCritic
from .symmetry import LIN_VEL, TorchMirror, action_mirror, critic_mirror, frame_mirror, history_mirror

LOG2PI = float(torch.log(torch.tensor(2 * torch.pi)))


def log_prob(mean: torch.Tensor, log_std: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
    return (-0.5 * ((a - mean) / log_std.exp()).square() - log_std - 0.5 * LOG2PI).sum(-1)


@dataclass
class Mirrors:
    obs: TorchMirror
    critic: TorchMirror
    action: TorchMirror
    vel: TorchMirror
    frame: TorchMirror

    @classmethod
    def for_profile(cls, p: PolicyProfile, device: torch.device | str = "cpu") -> Mirrors:
        return cls(history_mirror(p).torch(device), critic_mirror(p).torch(device), action_mirror(p).torch(device),
                   LIN_VEL.torch(device), frame_mirror(p).torch(device))


class Storage:
    """One iteration of T steps x N envs."""

    def __init__(self, t: int, n: int, obs: int, critic: int, act: int, frame: int, device: torch.device) -> None:
        z = lambda *s: torch.zeros(*s, device=device)
        self.obs, self.critic, self.actions = z(t, n, obs), z(t, n, critic), z(t, n, act)
        self.logp, self.values, self.rewards, self.dones = z(t, n), z(t, n), z(t, n), z(t, n)
        self.mean, self.vel = z(t, n, act), z(t, n, 3)
        self.next_frame = z(t, n, frame)
        self.adv, self.ret = z(t, n), z(t, n)
        self.t, self.n = t, n

    def gae(self, last_value: torch.Tensor, gamma: float, lam: float) -> None:
        nxt, acc = last_value, torch.zeros_like(last_value)
        for i in reversed(range(self.t)):
            alive = 1.0 - self.dones[i]
            delta = self.rewards[i] + gamma * nxt * alive - self.values[i]
            acc = delta + gamma * lam * alive * acc
            self.adv[i] = acc
            nxt = self.values[i]
        self.ret = self.adv + self.values
        a = self.adv
        self.adv = (a - a.mean()) / (a.std() + 1e-8)


class PPO:
    def __init__(self, ac: ActorCritic, cfg: PPOConfig, sym: SymmetryConfig, mirrors: Mirrors,
                 est: EstimatorConfig | None = None) -> None:
        self.ac, self.cfg, self.sym, self.m = ac, cfg, sym, mirrors
        self.est = est or EstimatorConfig()
        self.lr = cfg.lr
        self.opt = torch.optim.Adam(ac.policy_parameters(), lr=self.lr)  # lr adapted on the KL
        self.est_opt = torch.optim.Adam(ac.estimator.parameters(), lr=self.est.lr)  # fixed lr (HIM)

    def _batch(self, st: Storage) -> dict[str, torch.Tensor]:
        flat = lambda x: x.reshape(st.t * st.n, *x.shape[2:])
        keys = ("obs", "critic", "actions", "logp", "values", "mean", "vel", "next_frame", "adv", "ret")
        b = {k: flat(getattr(st, k)) for k in keys}
        if self.sym.enabled:
            b["m_obs"], b["m_act"] = self.m.obs(b["obs"]), self.m.action(b["actions"])
            b["m_critic"], b["m_vel"] = self.m.critic(b["critic"]), self.m.vel(b["vel"])
            b["m_next_frame"] = self.m.frame(b["next_frame"])
        return b

    def update(self, st: Storage, gen: torch.Generator | None = None) -> dict[str, float]:
        cfg, sym = self.cfg, self.sym
        b = self._batch(st)
        total = st.t * st.n
        mb = total // cfg.minibatches
        stats = {k: 0.0 for k in ("surrogate", "value", "entropy", "sym_actor", "sym_critic", "estimator", "swap", "kl")}
        count = 0
        std_old = self.ac.log_std.detach().exp()
        for _ in range(cfg.epochs):
            perm = torch.randperm(total, generator=gen)
            for j in range(cfg.minibatches):
                idx = perm[j * mb:(j + 1) * mb]
                obs, crit, act = b["obs"][idx], b["critic"][idx], b["actions"][idx]
                logp_old, v_old, adv, ret = b["logp"][idx], b["values"][idx], b["adv"][idx], b["ret"][idx]
                vel, mean_old, next_frame = b["vel"][idx], b["mean"][idx], b["next_frame"][idx]
                if sym.enabled:
                    obs = torch.cat([obs, b["m_obs"][idx]])
                    crit = torch.cat([crit, b["m_critic"][idx]])
                    act = torch.cat([act, b["m_act"][idx]])
                    # A mirrored transition keeps its original's old log-probability: it is what a
                    # symmetric policy would give it. Re-evaluating log π_old(Ma | Mo) instead puts
                    # Ma deep in the tail of an asymmetric policy, and exp(logp - logp_old) then
                    # explodes: the surrogate reached 1e2 to 1e8 by iteration 450 of our G1 run,
                    # the symmetry loss grew 1000-fold and the returns collapsed.
                    logp_old = logp_old.repeat(2)
                    v_old, adv, ret = v_old.repeat(2), adv.repeat(2), ret.repeat(2)
                    vel = torch.cat([vel, b["m_vel"][idx]])
                    next_frame = torch.cat([next_frame, b["m_next_frame"][idx]])
                mean, vel_hat, z = self.ac.act_all(obs)
                value = self.ac.value(crit)
                log_std = self.ac.log_std
                logp = log_prob(mean, log_std, act)
                with torch.no_grad():  # KL of the originals against the collecting policy (adaptive lr)
                    n0 = len(idx)
                    std = log_std.exp()
                    kl = (torch.log(std / std_old) + (std_old.square() + (mean_old - mean[:n0]).square())
                          / (2 * std.square()) - 0.5).sum(-1).mean()
                if kl > 2 * cfg.desired_kl:
                    self.lr = max(1e-5, self.lr / 1.5)
                elif kl < cfg.desired_kl / 2:
                    self.lr = min(1e-2, self.lr * 1.5)
                for g in self.opt.param_groups:
                    g["lr"] = self.lr
                ratio = torch.exp(logp - logp_old)
                surr = -torch.min(ratio * adv, ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * adv).mean()
                v_clip = v_old + (value - v_old).clamp(-cfg.clip, cfg.clip)
                v_loss = torch.max((value - ret).square(), (v_clip - ret).square()).mean()
                entropy = (log_std + 0.5 * (1 + LOG2PI)).sum()
                est = (vel_hat - vel).square().mean()
                loss = surr + cfg.value_coef * v_loss - cfg.entropy_coef * entropy + cfg.estimator_coef * est
                if self.ac.contrastive:
                    e = self.est
                    swap = self.ac.estimator.swap_loss(z, next_frame, e.temperature, e.sinkhorn_eps, e.sinkhorn_iters)
                    loss = loss + swap  # the estimator's alone: the actor reads z detached
                    stats["swap"] += swap.item()
                if sym.enabled:
                    n0 = len(idx)
                    s_act = (mean[n0:] - self.m.action(mean[:n0])).square().mean()
                    s_val = (value[n0:] - value[:n0]).square().mean()
                    loss = loss + sym.actor_coef * s_act + sym.critic_coef * s_val
                    stats["sym_actor"] += s_act.item()
                    stats["sym_critic"] += s_val.item()
                # One backward pass; each optimizer clips and steps its own networks.
                self.opt.zero_grad(set_to_none=True)
                self.est_opt.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.ac.policy_parameters(), cfg.max_grad_norm)
                torch.nn.utils.clip_grad_norm_(self.ac.estimator.parameters(), self.est.max_grad_norm)
                self.opt.step()
                self.est_opt.step()
                stats["surrogate"] += surr.item()
                stats["value"] += v_loss.item()
                stats["entropy"] += entropy.item()
                stats["estimator"] += est.item()
                stats["kl"] += kl.item()
                count += 1
        out = {k: v / count for k, v in stats.items()}
        out["lr"] = self.lr
        out["std"] = self.ac.log_std.detach().exp().mean().item()
        return out
