"""The policy: image tokens and a state token into a transformer, a chunk of actions out.

A small ACT-style network (action chunking with a transformer, without the CVAE): a
four-layer strided CNN turns the camera image (72x96 by default) into 5x6 tokens, the measured
upper-body state is one more token, an encoder mixes them, and `chunk` learned queries
decode the next `chunk` actions (10 at 10 Hz: one second ahead). Inputs and outputs are
normalized with the dataset's statistics, which travel inside the checkpoint.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class PolicyConfig:
    state_dim: int
    action_dim: int
    chunk: int = 10
    width: int = 96  # input image (pixels): small enough to train on a CPU
    height: int = 72
    d_model: int = 64
    heads: int = 4
    layers: int = 2

    def to_dict(self) -> dict:
        return asdict(self)


class ImageTokens(nn.Module):
    def __init__(self, d: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(3, 32, 5, stride=2, padding=2), nn.GELU(),
            nn.Conv2d(32, 64, 3, stride=2, padding=1), nn.GELU(),
            nn.Conv2d(64, 64, 3, stride=2, padding=1), nn.GELU(),
            nn.Conv2d(64, d, 3, stride=2, padding=1),
        )

    def forward(self, images: torch.Tensor) -> torch.Tensor:  # [B, 3, H, W] in 0..1
        return self.net(images).flatten(2).transpose(1, 2)  # [B, tokens, d]


class ChunkPolicy(nn.Module):
    def __init__(self, cfg: PolicyConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.image = ImageTokens(d)
        with torch.no_grad():
            tokens = self.image(torch.zeros(1, 3, cfg.height, cfg.width)).shape[1]
        self.pos = nn.Parameter(torch.zeros(1, tokens + 1, d))
        self.state = nn.Linear(cfg.state_dim, d)
        enc = nn.TransformerEncoderLayer(d, cfg.heads, 2 * d, dropout=0.0, batch_first=True)
        dec = nn.TransformerDecoderLayer(d, cfg.heads, 2 * d, dropout=0.0, batch_first=True)
        self.encoder = nn.TransformerEncoder(enc, cfg.layers)
        self.decoder = nn.TransformerDecoder(dec, cfg.layers)
        self.queries = nn.Parameter(torch.randn(1, cfg.chunk, d) * 0.02)
        self.head = nn.Linear(d, cfg.action_dim)
        self.register_buffer("state_mean", torch.zeros(cfg.state_dim))
        self.register_buffer("state_std", torch.ones(cfg.state_dim))
        self.register_buffer("action_mean", torch.zeros(cfg.action_dim))
        self.register_buffer("action_std", torch.ones(cfg.action_dim))

    def set_normalization(self, state_mean, state_std, action_mean, action_std) -> None:
        for name, v in (("state_mean", state_mean), ("state_std", state_std), ("action_mean", action_mean),
                        ("action_std", action_std)):
            getattr(self, name).copy_(torch.as_tensor(v, dtype=torch.float32))

    def forward_normalized(self, images: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """images [B, H, W, 3] uint8, state [B, S] raw -> normalized actions [B, chunk, A]."""
        x = images.permute(0, 3, 1, 2).float() / 255.0
        s = (state - self.state_mean) / self.state_std
        tokens = torch.cat([self.state(s)[:, None], self.image(x)], dim=1) + self.pos
        memory = self.encoder(tokens)
        return self.head(self.decoder(self.queries.expand(len(state), -1, -1), memory))

    @torch.no_grad()
    def act(self, images: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """Raw actions [B, chunk, A]."""
        return self.forward_normalized(images, state) * self.action_std + self.action_mean
