"""The command mix C_t = [vx, vy, yaw rate, height], drawn for many envs at once."""

from __future__ import annotations

import numpy as np

from .config import EnvConfig


def sample_commands(rng: np.random.Generator, n: int, cfg: EnvConfig) -> np.ndarray:
    """A third squat (height only, zero velocity), a sixth stand at walk height, half walk.

    Of the walks, `single_axis_fraction` ask for one of vx, vy or yaw alone, and
    `squat_walk_fraction` walk at a lowered height; both are 0 in the paper's recipe.
    """
    u = rng.random(n)
    out = np.zeros((n, 4))
    out[:, 3] = cfg.walk_height
    squat = u < cfg.squat_fraction
    walk = u >= cfg.squat_fraction + cfg.stand_fraction
    out[squat, 3] = rng.uniform(*cfg.height, size=squat.sum())
    k = int(walk.sum())
    v = np.stack([rng.uniform(*cfg.vx, size=k), rng.uniform(*cfg.vy, size=k), rng.uniform(*cfg.yaw, size=k)], axis=1)
    if cfg.single_axis_fraction > 0:  # drawn only when asked, so the paper's mix keeps its random stream
        single = rng.random(k) < cfg.single_axis_fraction
        v[single] *= np.eye(3)[rng.integers(0, 3, size=k)[single]]
    out[walk, :3] = v
    if cfg.squat_walk_fraction > 0:
        heights = out[walk, 3]
        low = rng.random(k) < cfg.squat_walk_fraction
        heights[low] = rng.uniform(*cfg.walk_heights, size=int(low.sum()))
        out[walk, 3] = heights
    return out
