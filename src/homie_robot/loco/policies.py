"""Checkpoint formats behind one call: obs [1, N] float32 -> raw actions [A].

Chosen by file suffix in `FORMATS`: `.onnx` through onnxruntime (an optional extra,
one thread: a single robot's batch of one is latency-bound), `.pt`/`.ts` TorchScript.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from homie_robot.loco.profile import PolicyProfile


class LocoPolicy(Protocol):
    def __call__(self, obs: np.ndarray) -> np.ndarray: ...


class OnnxPolicy:
    def __init__(self, path: Path, profile: PolicyProfile) -> None:
        try:
            import onnxruntime as ort
        except ImportError:
            raise RuntimeError("ONNX checkpoints need onnxruntime: pip install 'homie[onnx]'") from None
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        names = [i.name for i in self.session.get_inputs()]
        if profile.input not in names:
            raise ValueError(f"{path}: no input {profile.input!r} (has {names})")
        width = self.session.get_inputs()[0].shape[-1]
        if isinstance(width, int) and width != profile.obs_size:
            raise ValueError(f"{path}: input width {width}, profile {profile.name} builds {profile.obs_size}")
        self.input, self.output = profile.input, profile.output

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.session.run([self.output], {self.input: obs})[0][0]


class TorchScriptPolicy:
    def __init__(self, path: Path, profile: PolicyProfile) -> None:
        import torch

        torch.set_num_threads(1)
        self.torch = torch
        self.module = torch.jit.load(str(path), map_location="cpu").eval()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        with self.torch.inference_mode():
            return self.module(self.torch.from_numpy(obs)).numpy()[0]


FORMATS: dict[str, Callable[[Path, PolicyProfile], LocoPolicy]] = {
    ".onnx": OnnxPolicy,
    ".pt": TorchScriptPolicy,
    ".ts": TorchScriptPolicy,
}


def load_policy(path: Path, profile: PolicyProfile) -> LocoPolicy:
    if not path.is_file():
        raise ValueError(f"policy checkpoint {path}: no such file")
    try:
        factory = FORMATS[path.suffix]
    except KeyError:
        raise ValueError(f"policy checkpoint {path}: unknown format (known: {', '.join(FORMATS)})") from None
    return factory(path, profile)
