"""LeRobot policy checkpoints (ACT, Diffusion, SmolVLA, ...) as π_auto's model.

`lerobot-train` saves a policy as a folder with LeRobot's `config.json` and
`model.safetensors` (`<output_dir>/checkpoints/<step>/pretrained_model`). homie-policy loads
such a folder with LeRobot's own classes, the policy and its pre- and post-processors
(normalization with the training set's statistics), and asks it for a chunk of actions at
the dataset's rate, as it asks homie's own model; the sender, the lease (SOURCE_AUTO), the
ensembling and the takeover are the same.

The joint layout, rate and camera come from the dataset the checkpoint names in its
`train_config.json`, which must be a homie recording (its `meta/info.json`), so the state
and action names can be checked against the robot profile. LeRobot 0.6 needs Python 3.12:
homie-policy then runs in that environment (docs/pi-auto.md).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

NEEDS = "pip install 'lerobot==0.6.1' in a Python 3.12 environment with homie (docs/pi-auto.md, LeRobot)"


def is_lerobot_checkpoint(path: Path) -> bool:
    path = Path(path)
    return (path / "config.json").is_file() and (path / "model.safetensors").is_file()


@dataclass(frozen=True)
class Geometry:
    """What π_auto's driver asks of a model's configuration."""

    width: int
    height: int
    chunk: int


class LeRobotPolicy:
    """`act(rgb [1, H, W, 3] uint8, state [1, S]) -> actions [1, T, A]`, like homie's ChunkPolicy."""

    def __init__(self, path: Path, device: str = "cpu") -> None:
        try:
            from lerobot.configs.policies import PreTrainedConfig
            from lerobot.configs.types import FeatureType
            from lerobot.policies.factory import get_policy_class, make_pre_post_processors
            from lerobot.policies.utils import prepare_observation_for_inference
        except ImportError as exc:
            raise ValueError(f"{path} is a LeRobot checkpoint and LeRobot is not importable here ({exc}): {NEEDS}") from None
        cfg = PreTrainedConfig.from_pretrained(str(path))
        cfg.device = device
        self.kind = cfg.type
        self.policy = get_policy_class(cfg.type).from_pretrained(str(path), config=cfg).eval()
        self.pre, self.post = make_pre_post_processors(
            cfg, pretrained_path=str(path), preprocessor_overrides={"device_processor": {"device": device}})
        images = [k for k, f in cfg.input_features.items() if f.type is FeatureType.VISUAL]
        if len(images) != 1:
            raise ValueError(f"{path}: homie-policy feeds one camera, this {cfg.type} policy takes {len(images)}: {images}")
        self.camera_key = images[0]
        _, h, w = cfg.input_features[self.camera_key].shape
        self.cfg = Geometry(width=int(w), height=int(h), chunk=int(getattr(cfg, "n_action_steps", 1) or 1))
        self.device = device
        self._prepare = prepare_observation_for_inference

    def eval(self) -> "LeRobotPolicy":
        return self

    def act(self, rgb: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        obs = {"observation.state": state[0].cpu().numpy().astype(np.float32), self.camera_key: rgb[0].cpu().numpy()}
        batch = self.pre(self._prepare(obs, torch.device(self.device)))
        with torch.inference_mode():
            chunk = self.policy.predict_action_chunk(batch)
        out = self.post(chunk)
        return out if out.dim() == 3 else out[:, None]  # a policy that gives one action: a chunk of one


def load_lerobot(path: Path, device: str = "cpu") -> tuple[LeRobotPolicy, dict]:
    """The policy, and the layout of the homie dataset it was trained on."""
    path = Path(path)
    try:
        root = json.loads((path / "train_config.json").read_text())["dataset"]["root"]
        info = json.loads((Path(root) / "meta" / "info.json").read_text())
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: the LeRobot checkpoint must name the homie dataset it was trained on "
                         f"(train_config.json dataset.root, with its meta/info.json): {exc}") from None
    model = LeRobotPolicy(path, device)
    feats = info["features"]
    meta = {"fps": info["fps"], "state_names": list(feats["observation.state"]["names"]),
            "action_names": list(feats["action"]["names"]), "camera_key": model.camera_key}
    return model, meta
