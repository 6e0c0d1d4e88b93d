"""π_loco architectures as plain numpy, so a checkpoint can be weights only: data, never code.

A TorchScript file is a program (loading one runs what it says), so homie's own checkpoints
are `.npz` arrays read with pickling off, and the computation lives here, named by the
policy profile's `network`. `him` is what homie-train-loco trains (the HIM estimator of the
paper): an ELU MLP reads the whole history and gives the base velocity (3) and a latent
that is normalized to unit length; a second ELU MLP reads the newest frame, the velocity
and the latent and gives the raw leg actions. Layer sizes come from the arrays' shapes and
are checked against the profile, so a file that does not fit is refused when it loads, not
on the first tick.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

Layers = list[tuple[np.ndarray, np.ndarray]]


def elu(x: np.ndarray) -> np.ndarray:
    return np.where(x > 0, x, np.expm1(np.minimum(x, 0.0)))


def run_mlp(x: np.ndarray, layers: Layers) -> np.ndarray:
    for i, (w, b) in enumerate(layers):
        x = x @ w.T + b
        if i < len(layers) - 1:
            x = elu(x)
    return x


def mlp_layers(arrays: dict[str, np.ndarray], prefix: str, where: str) -> Layers:
    """The Linear layers `<prefix><k>.weight` / `.bias` in order of k, each fed by the one before."""
    ks = sorted(int(name[len(prefix):].split(".")[0]) for name in arrays
                if name.startswith(prefix) and name.endswith(".weight") and name[len(prefix):].split(".")[0].isdigit())
    if not ks:
        raise ValueError(f"{where}: no layers {prefix}<k>.weight")
    layers: Layers = []
    for k in ks:
        w, b = arrays[f"{prefix}{k}.weight"], arrays.get(f"{prefix}{k}.bias")
        if w.ndim != 2 or b is None or b.shape != (w.shape[0],):
            raise ValueError(f"{where}: layer {prefix}{k} is not a weight matrix with its bias")
        if layers and layers[-1][0].shape[0] != w.shape[1]:
            raise ValueError(f"{where}: layer {prefix}{k} takes {w.shape[1]} inputs, the one before gives {layers[-1][0].shape[0]}")
        layers.append((w.astype(np.float32), b.astype(np.float32)))
    return layers


class HimNetwork:
    """obs [1, history * frame] -> raw actions [A], as homie-train-loco's DeployedPolicy computes it."""

    def __init__(self, arrays: dict[str, np.ndarray], obs_size: int, n_actions: int, where: str) -> None:
        self.estimator = mlp_layers(arrays, "estimator.net.", where)
        self.actor = mlp_layers(arrays, "actor.", where)
        est_in, est_out = self.estimator[0][0].shape[1], self.estimator[-1][0].shape[0]
        act_in, act_out = self.actor[0][0].shape[1], self.actor[-1][0].shape[0]
        self.latent = est_out - 3
        self.frame = act_in - 3 - self.latent
        if est_in != obs_size:
            raise ValueError(f"{where}: the estimator reads {est_in} values, the profile builds {obs_size}")
        if act_out != n_actions:
            raise ValueError(f"{where}: the actor gives {act_out} actions, the profile drives {n_actions} joints")
        if self.latent < 1 or not 0 < self.frame <= obs_size:
            raise ValueError(f"{where}: estimator output {est_out} and actor input {act_in} do not fit together")

    def batch(self, obs: np.ndarray) -> np.ndarray:
        """obs [B, N] -> actions [B, A]."""
        obs = np.asarray(obs, dtype=np.float32)
        out = run_mlp(obs, self.estimator)
        vel, z = out[:, :3], out[:, 3:]
        z = z / np.maximum(np.linalg.norm(z, axis=-1, keepdims=True), 1e-12)
        x = np.concatenate([obs[:, obs.shape[1] - self.frame:], vel, z], axis=-1)
        return run_mlp(x, self.actor)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.batch(obs)[0]


NETWORKS: dict[str, Callable[[dict[str, np.ndarray], int, int, str], HimNetwork]] = {
    "him": HimNetwork,
}
