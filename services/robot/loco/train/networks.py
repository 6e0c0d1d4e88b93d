"""The paper's three networks (HIM-style): estimator, actor, critic; ELU MLPs.

The estimator reads the six-frame history and outputs the base velocity (supervised) and
a 32-d latent (trained by the policy gradient through the actor); the actor sees the
newest frame plus that estimate; the critic sees a clean frame plus the true velocity.
`DeployedPolicy` is what gets exported: history in, mean action out.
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


class Estimator(nn.Module):
    def __init__(self, obs_size: int, cfg: NetConfig) -> None:
        super().__init__()
        self.net = mlp([obs_size, *cfg.estimator, 3 + cfg.latent])

    def forward(self, hist: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.net(hist)
        return out[..., :3], nn.functional.normalize(out[..., 3:], dim=-1)


class ActorCritic(nn.Module):
    def __init__(self, obs_size: int, frame_size: int, critic_size: int, n_act: int, cfg: NetConfig,
                 init_std: float) -> None:
        super().__init__()
        self.frame_size = frame_size
        self.estimator = Estimator(obs_size, cfg)
        self.actor = mlp([frame_size + 3 + cfg.latent, *cfg.actor, n_act])
        self.critic = mlp([critic_size, *cfg.critic, 1])
        self.log_std = nn.Parameter(torch.full((n_act,), float(init_std)).log())

    def act_mean(self, hist: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean action and estimated velocity; the velocity enters the actor detached so only its
        regression loss shapes it, while the latent learns from the policy gradient."""
        vel, z = self.estimator(hist)
        frame = hist[..., -self.frame_size:]
        return self.actor(torch.cat([frame, vel.detach(), z], dim=-1)), vel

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
