"""Export to the runner's format: TorchScript `<name>.pt` and its profile `<name>.toml` beside it."""

from __future__ import annotations

import copy
import re
import warnings
from importlib import resources
from pathlib import Path

import torch

from .networks import ActorCritic, DeployedPolicy


def profile_text(policy_profile: str, name: str) -> str:
    """The policy profile the trainer used, renamed: the checkpoint sees and drives exactly that."""
    if policy_profile.endswith(".toml"):
        text = Path(policy_profile).read_text()
    else:
        text = resources.files("homie_robot.loco").joinpath(f"profiles/{policy_profile}.toml").read_text()
    header = f"# Exported by homie-train-loco from profile {policy_profile!r}.\n"
    return header + re.sub(r'(?m)^name = ".*"$', f'name = "{name}"', text, count=1)


def export(ac: ActorCritic, obs_size: int, policy_profile: str, path: Path) -> Path:
    path = Path(path).with_suffix(".pt")
    path.parent.mkdir(parents=True, exist_ok=True)
    module = DeployedPolicy(copy.deepcopy(ac).cpu())
    module.eval()
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # TorchScript is the runner's format
        scripted = torch.jit.trace(module, torch.zeros(1, obs_size))
    scripted.save(str(path))
    path.with_suffix(".toml").write_text(profile_text(policy_profile, path.stem))
    return path
