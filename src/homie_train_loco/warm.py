"""Start a run from another run's networks after the observation frame grew (a gait clock).

A resume (`--resume`) continues a run exactly and needs the same shapes everywhere. A warm
start (`--init`) takes the learner and nothing of the envs: where a first layer reads frames that now
carry more inputs at their end, each old column goes to its input's new place and the new
inputs start at zero weight, so the policy acts exactly as before until training finds a
use for them. The optimizers' moments and PPO's adapted learning rate carry over too (the
new columns' moments at zero), as do the iteration count and the curriculum's ratio; the
envs start fresh. Why the moments: a fresh Adam moves every weight by about its learning
rate on the first step, and that alone made the shipped 4 950 fall within a second in half
its episodes.
"""

from __future__ import annotations

import numpy as np
import torch

from .networks import ActorCritic


def moved_columns(old_in: int, new_in: int, frames: int, new_frame: int) -> np.ndarray:
    """Where each of a first layer's `old_in` inputs sits among `new_in`: `frames` frames, each
    grown at its end to `new_frame`, then the rest (estimates, velocity) unchanged."""
    grown = new_in - old_in
    if grown % frames:
        raise ValueError(f"{old_in} -> {new_in} inputs do not grow each of {frames} frames alike")
    old_frame = new_frame - grown // frames
    cols = [k * new_frame + j for k in range(frames) for j in range(old_frame)]
    tail = old_in - frames * old_frame
    return np.array(cols + [frames * new_frame + j for j in range(tail)], dtype=np.int64)


def grow(old: torch.Tensor, shape: torch.Size, name: str, history: int, frame_size: int) -> torch.Tensor:
    """`old` as a tensor of `shape`: itself if it fits, else a first layer widened (zeros added)."""
    if old.shape == shape:
        return old
    if old.dim() != 2 or old.shape[0] != shape[0] or old.shape[1] > shape[1]:
        raise ValueError(f"{name}: {tuple(old.shape)} cannot grow into {tuple(shape)}")
    frames = history if name.startswith("estimator.net.") else 1
    cols = torch.from_numpy(moved_columns(old.shape[1], shape[1], frames, frame_size))
    out = torch.zeros(shape, dtype=old.dtype)
    out[:, cols] = old
    return out


def load_grown(ac: ActorCritic, saved: dict[str, torch.Tensor], history: int) -> list[str]:
    """Load `saved` into `ac`, widening the first layers that read frames; returns their names."""
    own = ac.state_dict()
    if set(own) != set(saved):
        raise ValueError(f"state does not fit these networks: {sorted(set(own) ^ set(saved))}")
    grown = {name: grow(saved[name], new.shape, name, history, ac.frame_size) for name, new in own.items()}
    ac.load_state_dict(grown)
    return [name for name in own if saved[name].shape != own[name].shape]


def grown_optimizer(opt: torch.optim.Optimizer, saved: dict, names: list[str], history: int, frame_size: int) -> None:
    """Load a saved Adam's state into `opt`, whose parameters are `names` in order, each moment
    widened as its parameter was."""
    params = opt.param_groups[0]["params"]
    state = {}
    for i, moments in saved["state"].items():
        shape = params[int(i)].shape
        state[i] = {k: grow(v, shape, names[int(i)], history, frame_size) if torch.is_tensor(v) and v.dim() == 2 else v
                    for k, v in moments.items()}
    group = saved["param_groups"][0]
    opt.load_state_dict({"state": state, "param_groups": [{**group, "params": list(range(len(params)))}]})
