"""Checkpoint formats behind one call: obs [1, N] float32 -> raw actions [A].

Chosen by file suffix in `FORMATS`: `.npz`, weights only, run by the profile's network in
numpy (loco/networks.py; what homie ships and homie-train-loco exports); `.onnx` through
onnxruntime (an optional extra, one thread: a single robot's batch of one is
latency-bound); `.pt`/`.ts` TorchScript, which is a program and so loads only when asked
for by name (`allow_code`, the robot's `--allow-torchscript`). Every format is checked
against the profile when it loads, and a file that is not what its name says is one
ValueError, never a traceback from the library underneath.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from homie_robot.loco.networks import NETWORKS
from homie_robot.loco.profile import PolicyProfile

CODE_FORMATS = (".pt", ".ts")


class LocoPolicy(Protocol):
    def __call__(self, obs: np.ndarray) -> np.ndarray: ...


class NpzPolicy:
    def __init__(self, path: Path, profile: PolicyProfile) -> None:
        try:
            with np.load(path, allow_pickle=False) as f:
                arrays = {k: f[k] for k in f.files}
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise ValueError(f"policy checkpoint {path}: not a weights file (.npz): {exc}") from None
        try:
            network = NETWORKS[profile.network]
        except KeyError:
            raise ValueError(f"policy profile {profile.name}: unknown network {profile.network!r} "
                             f"(known: {', '.join(NETWORKS)})") from None
        self.net = network(arrays, profile.obs_size, len(profile.actions), f"policy checkpoint {path}")
        check_output(self, path, profile)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.net(obs)

    def batch(self, obs: np.ndarray) -> np.ndarray:
        """obs [B, N] -> actions [B, A], for evaluating many episodes at once."""
        return self.net.batch(obs)


class OnnxPolicy:
    def __init__(self, path: Path, profile: PolicyProfile) -> None:
        try:
            import onnxruntime as ort
        except ImportError:
            raise RuntimeError("ONNX checkpoints need onnxruntime: pip install 'homie[onnx]'") from None
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime's own error types (InvalidProtobuf, Fail, ...)
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ValueError(f"policy checkpoint {path}: not a loadable ONNX model: {first}") from None
        names = [i.name for i in self.session.get_inputs()]
        if profile.input not in names:
            raise ValueError(f"{path}: no input {profile.input!r} (has {names})")
        width = self.session.get_inputs()[0].shape[-1]
        if isinstance(width, int) and width != profile.obs_size:
            raise ValueError(f"{path}: input width {width}, profile {profile.name} builds {profile.obs_size}")
        self.input, self.output = profile.input, profile.output
        check_output(self, path, profile)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.session.run([self.output], {self.input: obs})[0][0]


class TorchScriptPolicy:
    def __init__(self, path: Path, profile: PolicyProfile) -> None:
        import torch

        torch.set_num_threads(1)
        self.torch = torch
        try:
            self.module = torch.jit.load(str(path), map_location="cpu").eval()
        except Exception as exc:  # torch's loader raises RuntimeError and others on a bad file
            raise ValueError(f"policy checkpoint {path}: not a TorchScript module: {type(exc).__name__}") from None
        check_output(self, path, profile)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        with self.torch.inference_mode():
            return self.module(self.torch.from_numpy(obs)).numpy()[0]


def check_output(policy: LocoPolicy, path: Path, profile: PolicyProfile) -> None:
    """Run the loaded model once on a zero observation: the wrong shape is refused now, not on the first tick."""
    try:
        out = np.asarray(policy(np.zeros((1, profile.obs_size), dtype=np.float32)))
    except Exception as exc:
        raise ValueError(f"policy checkpoint {path}: fails on a {profile.obs_size}-value observation "
                         f"(profile {profile.name}): {type(exc).__name__}") from None
    if out.shape != (len(profile.actions),):
        raise ValueError(f"policy checkpoint {path}: gives {out.shape} actions, profile {profile.name} drives "
                         f"{len(profile.actions)} joints")


FORMATS: dict[str, Callable[[Path, PolicyProfile], LocoPolicy]] = {
    ".npz": NpzPolicy,
    ".onnx": OnnxPolicy,
    ".pt": TorchScriptPolicy,
    ".ts": TorchScriptPolicy,
}


def load_policy(path: Path, profile: PolicyProfile, allow_code: bool = False) -> LocoPolicy:
    if not path.is_file():
        raise ValueError(f"policy checkpoint {path}: no such file")
    try:
        factory = FORMATS[path.suffix]
    except KeyError:
        raise ValueError(f"policy checkpoint {path}: unknown format (known: {', '.join(FORMATS)})") from None
    if path.suffix in CODE_FORMATS and not allow_code:
        raise ValueError(f"policy checkpoint {path} is TorchScript, which is a program, not data: load it only if "
                         "you trust its source, with --allow-torchscript (or export its weights as .npz)")
    return factory(path, profile)
