"""The paper's three networks (HIM, Long et al. 2024): estimator, actor, critic; ELU MLPs.

The estimator reads the six-frame history and outputs the base velocity (regressed) and a
32-d unit latent. With `contrastive` on (HIM, the paper) the latent is trained by a swapped
prototype-assignment loss against a target network's encoding of the next frame, and the
actor sees both estimates detached, so only the estimator's own losses shape it; with it
off the latent learns from the policy gradient instead. The actor sees the newest frame
plus the estimate; the critic sees a clean frame plus the true velocity. `DeployedPolicy`
is what gets exported: history in, mean action out.
"""

from __future__ import annotations

import torch
from torch import nn

from .config import NetConfig


def mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ELU())
    return nn.Sequential(*layers)


@torch.no_grad()
def sinkhorn(scores: torch.Tensor, eps: float, iters: int) -> torch.Tensor:
    """Soft assignments [B, K] of B samples to K prototypes with every prototype used equally.

    Sinkhorn-Knopp on exp(scores / eps): alternately give each prototype 1/K of the mass and
    each sample 1/B; rows of the result sum to 1. The max is subtracted first for float32.
    """
    q = torch.exp((scores - scores.max()) / eps)
    q = q / q.sum()
    b, k = q.shape
    for _ in range(iters):
        q = q / (q.sum(0, keepdim=True) * k)
        q = q / (q.sum(1, keepdim=True) * b)
    return q * b


class Estimator(nn.Module):
    def __init__(self, obs_size: int, frame_size: int, cfg: NetConfig) -> None:
        super().__init__()
        self.net = mlp([obs_size, *cfg.estimator, 3 + cfg.latent])  # the encoder
        self.target = mlp([frame_size, *cfg.target, cfg.latent])
        self.proto = nn.Embedding(cfg.prototypes, cfg.latent)

    def forward(self, hist: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.net(hist)
        return out[..., :3], nn.functional.normalize(out[..., 3:], dim=-1)

    def swap_loss(self, z: torch.Tensor, next_frame: torch.Tensor, temperature: float, eps: float,
                  iters: int) -> torch.Tensor:
        """SwAV's swapped prediction between the history's latent z and the next frame's encoding.

        Each side predicts the other's prototype assignment (Sinkhorn codes, no gradient), so z
        must carry what the next frame will show; averaged over samples and prototypes as HIM does.
        """
        with torch.no_grad():
            self.proto.weight.copy_(nn.functional.normalize(self.proto.weight, dim=-1))
        z_next = nn.functional.normalize(self.target(next_frame), dim=-1)
        s, t = z @ self.proto.weight.T, z_next @ self.proto.weight.T
        q_s, q_t = sinkhorn(s, eps, iters), sinkhorn(t, eps, iters)
        log_s, log_t = nn.functional.log_softmax(s / temperature, -1), nn.functional.log_softmax(t / temperature, -1)
        return -0.5 * (q_s * log_t + q_t * log_s).mean()


class ActorCritic(nn.Module):
    def __init__(self, obs_size: int, frame_size: int, critic_size: int, n_act: int, cfg: NetConfig,
                 init_std: float, contrastive: bool = True) -> None:
        super().__init__()
        self.frame_size = frame_size
        self.contrastive = contrastive
        self.estimator = Estimator(obs_size, frame_size, cfg)
        self.actor = mlp([frame_size + 3 + cfg.latent, *cfg.actor, n_act])
        self.critic = mlp([critic_size, *cfg.critic, 1])
        self.log_std = nn.Parameter(torch.full((n_act,), float(init_std)).log())

    def policy_parameters(self) -> list[nn.Parameter]:
        """Actor, critic and action noise: PPO's optimizer. The estimator has its own (HIM)."""
        return [*self.actor.parameters(), *self.critic.parameters(), self.log_std]

    def act_all(self, hist: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Mean action, estimated velocity and latent. The velocity always enters the actor
        detached (only its regression shapes it); the latent too when it is contrastive."""
        vel, z = self.estimator(hist)
        frame = hist[..., -self.frame_size:]
        z_in = z.detach() if self.contrastive else z
        return self.actor(torch.cat([frame, vel.detach(), z_in], dim=-1)), vel, z

    def act_mean(self, hist: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, vel, _ = self.act_all(hist)
        return mean, vel

    def value(self, critic_obs: torch.Tensor) -> torch.Tensor:
        return self.critic(critic_obs).squeeze(-1)


class DeployedPolicy(nn.Module):
    """obs [B, history * frame] -> raw leg actions [B, A]: what the runner loads."""

    def __init__(self, ac: ActorCritic) -> None:
        super().__init__()
        self.estimator = ac.estimator
        self.actor = ac.actor
        self.frame_size = ac.frame_size

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        vel, z = self.estimator(obs)
        frame = obs[:, obs.shape[1] - self.frame_size:]
        return self.actor(torch.cat([frame, vel, z], dim=-1))
