"""The policy: image tokens and a state token into a transformer, a chunk of actions out.

A small ACT-style network (action chunking with a transformer, without the CVAE): a
four-layer strided CNN turns the camera image (72x96 by default) into 5x6 tokens, the measured
upper-body state is one more token, an encoder mixes them, and `chunk` learned queries
decode the next `chunk` actions (10 at 10 Hz: one second ahead). Inputs and outputs are
normalized with the dataset's statistics, which travel inside the checkpoint.

Two optional inputs, off in the first checkpoints (so they load as they were trained):
- `keypoints`: a spatial softmax over the CNN's stride-4 features (18x24) gives each of K
  learned feature maps the image point where it is strongest, one token each. A 5x6 grid
  of tokens says roughly where the can is; a grasp needs it to a centimetre, and an
  expected position over the whole map is finer than any one token.
- `time_input`: the seconds since the robot began to follow the policy (a recording counts
  its timestamps the same way), one token. The expert's
  phases are timed: with the can hidden under the open hand, image and joints look the
  same while it hovers and just before it goes down, and only the clock tells them apart.

And one for training only, `aux_dim`: an extra decoder query whose output is trained to say
where the task scene laid its props out (data.py), so that the image encoder learns to find
the can and the tray; the actions never read it directly, and deployment does not need it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

CLOCK_S = 20.0  # the time input's unit: about one demonstration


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
    keypoints: int = 0  # spatial-softmax keypoint tokens (0: none)
    time_input: bool = False  # a token for the seconds since the robot began to follow the policy
    aux_dim: int = 0  # an extra decoder query trained to say where the scene's props started (0: none)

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

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """[B, 3, H, W] in 0..1 -> ([B, tokens, d], the stride-4 features [B, 64, H/4, W/4])."""
        fine = self.net[:4](images)
        return self.net[4:](fine).flatten(2).transpose(1, 2), fine


class Keypoints(nn.Module):
    """K feature maps, each softmaxed over the image, to the expected (x, y) in -1..1, one token each."""

    def __init__(self, channels: int, k: int, d: int) -> None:
        super().__init__()
        self.maps = nn.Conv2d(channels, k, 1)
        self.embed = nn.Linear(2, d)
        self.ident = nn.Parameter(torch.randn(1, k, d) * 0.02)

    def positions(self, fine: torch.Tensor) -> torch.Tensor:
        """[B, C, h, w] features -> [B, K, 2]: each map's expected (x, y), -1..1 left to right, top to bottom."""
        m = self.maps(fine)
        b, k, h, w = m.shape
        p = torch.softmax(m.flatten(2), dim=-1).view(b, k, h, w)
        ys = torch.linspace(-1.0, 1.0, h, device=m.device)
        xs = torch.linspace(-1.0, 1.0, w, device=m.device)
        return torch.stack([(p.sum(2) * xs).sum(-1), (p.sum(3) * ys).sum(-1)], dim=-1)

    def forward(self, fine: torch.Tensor) -> torch.Tensor:
        return self.embed(self.positions(fine)) + self.ident


class ChunkPolicy(nn.Module):
    def __init__(self, cfg: PolicyConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.image = ImageTokens(d)
        with torch.no_grad():
            tokens = self.image(torch.zeros(1, 3, cfg.height, cfg.width))[0].shape[1]
        self.pos = nn.Parameter(torch.zeros(1, tokens + 1, d))
        self.state = nn.Linear(cfg.state_dim, d)
        self.keypoints = Keypoints(64, cfg.keypoints, d) if cfg.keypoints else None
        self.clock = nn.Linear(2, d) if cfg.time_input else None
        enc = nn.TransformerEncoderLayer(d, cfg.heads, 2 * d, dropout=0.0, batch_first=True)
        dec = nn.TransformerDecoderLayer(d, cfg.heads, 2 * d, dropout=0.0, batch_first=True)
        self.encoder = nn.TransformerEncoder(enc, cfg.layers)
        self.decoder = nn.TransformerDecoder(dec, cfg.layers)
        self.queries = nn.Parameter(torch.randn(1, cfg.chunk + (1 if cfg.aux_dim else 0), d) * 0.02)
        self.head = nn.Linear(d, cfg.action_dim)
        self.aux_head = nn.Linear(d, cfg.aux_dim) if cfg.aux_dim else None
        self.register_buffer("state_mean", torch.zeros(cfg.state_dim))
        self.register_buffer("state_std", torch.ones(cfg.state_dim))
        self.register_buffer("action_mean", torch.zeros(cfg.action_dim))
        self.register_buffer("action_std", torch.ones(cfg.action_dim))

    def set_normalization(self, state_mean, state_std, action_mean, action_std) -> None:
        for name, v in (("state_mean", state_mean), ("state_std", state_std), ("action_mean", action_mean),
                        ("action_std", action_std)):
            getattr(self, name).copy_(torch.as_tensor(v, dtype=torch.float32))

    def forward_normalized(self, images: torch.Tensor, state: torch.Tensor,
                           t: torch.Tensor | None = None) -> torch.Tensor:
        """images [B, H, W, 3] uint8, state [B, S] raw, t [B] s since the robot began to follow
        the policy (read only with `time_input`) -> normalized actions [B, chunk, A]."""
        return self.forward_train(images, state, t)[0]

    def forward_train(self, images: torch.Tensor, state: torch.Tensor,
                      t: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor | None]:
        """(normalized actions [B, chunk, A], the auxiliary output [B, aux_dim] or None)."""
        x = images.permute(0, 3, 1, 2).float() / 255.0
        s = (state - self.state_mean) / self.state_std
        grid, fine = self.image(x)
        tokens = [torch.cat([self.state(s)[:, None], grid], dim=1) + self.pos]
        if self.keypoints is not None:
            tokens.append(self.keypoints(fine))
        if self.clock is not None:
            if t is None:
                raise ValueError("this policy reads the time since the robot began to follow it: pass t")
            u = t.float()[:, None] / CLOCK_S
            tokens.append(self.clock(torch.cat([u, torch.tanh(u)], dim=1))[:, None])
        memory = self.encoder(torch.cat(tokens, dim=1))
        out = self.decoder(self.queries.expand(len(state), -1, -1), memory)
        actions = self.head(out[:, :self.cfg.chunk])
        return actions, (self.aux_head(out[:, self.cfg.chunk]) if self.aux_head is not None else None)

    @torch.no_grad()
    def act(self, images: torch.Tensor, state: torch.Tensor, t: torch.Tensor | None = None) -> torch.Tensor:
        """Raw actions [B, chunk, A]."""
        return self.forward_normalized(images, state, t) * self.action_std + self.action_mean
