"""The command mix C_t = [vx, vy, yaw rate, height], drawn for many envs at once."""

from __future__ import annotations

import numpy as np

from .config import EnvConfig


def sample_commands(rng: np.random.Generator, n: int, cfg: EnvConfig) -> np.ndarray:
    """A third squat (height only, zero velocity), a sixth stand at walk height, half walk."""
    u = rng.random(n)
    out = np.zeros((n, 4))
    out[:, 3] = cfg.walk_height
    squat = u < cfg.squat_fraction
    walk = u >= cfg.squat_fraction + cfg.stand_fraction
    out[squat, 3] = rng.uniform(*cfg.height, size=squat.sum())
    k = int(walk.sum())
    out[walk, 0] = rng.uniform(*cfg.vx, size=k)
    out[walk, 1] = rng.uniform(*cfg.vy, size=k)
    out[walk, 2] = rng.uniform(*cfg.yaw, size=k)
    return out
