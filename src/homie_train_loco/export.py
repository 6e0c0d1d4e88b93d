"""Export to the runner's format: weights `<name>.npz` and the profile `<name>.toml` beside it.

The runner computes the network itself (homie_robot/loco/networks.py, `him`) from these
arrays, so what the trainer hands over is data: loading it runs nothing from the file, as
loading a TorchScript module would. Only the estimator's encoder and the actor are kept; the
target network and prototypes are training-only. `python -m homie_train_loco.export OLD.pt
NEW.npz` turns a TorchScript checkpoint of ours (before this format) into weights, for
files whose source you trust: it has to load the program to read them.
"""

from __future__ import annotations

import re
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import torch

from homie_robot.loco.profile import resolved_text

from .networks import ActorCritic

POLICY_SUFFIX = ".npz"
KEPT = ("estimator.net.", "actor.")  # the deployed computation's layers (DeployedPolicy)


def profile_text(policy_profile: str, name: str) -> str:
    """The policy profile the trainer used, renamed and written out whole (no `extends`): the
    checkpoint sees and drives exactly that, whatever later becomes of the shipped profiles."""
    if policy_profile.endswith(".toml"):
        text = Path(policy_profile).read_text()
    else:
        text = resources.files("homie_robot.loco").joinpath(f"profiles/{policy_profile}.toml").read_text()
    text = resolved_text(text, policy_profile)
    header = f"# Exported by homie-train-loco from profile {policy_profile!r}.\n"
    return header + re.sub(r'(?m)^name = ".*"$', f'name = "{name}"', text, count=1)


def save_weights(state: dict[str, torch.Tensor], path: Path) -> None:
    arrays = {k: v.detach().cpu().float().numpy() for k, v in state.items() if k.startswith(KEPT)}
    tmp = path.with_name(path.name + ".tmp.npz")  # whole or not at all: the runner may be reading it
    np.savez(tmp, **arrays)
    tmp.replace(path)


def export(ac: ActorCritic, obs_size: int, policy_profile: str, path: Path) -> Path:
    path = Path(path).with_suffix(POLICY_SUFFIX)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {f"estimator.{k}": v for k, v in ac.estimator.state_dict().items()}
    state.update({f"actor.{k}": v for k, v in ac.actor.state_dict().items()})
    save_weights(state, path)
    path.with_suffix(".toml").write_text(profile_text(policy_profile, path.stem))
    return path


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2 or not args[0].endswith((".pt", ".ts")) or not args[1].endswith(POLICY_SUFFIX):
        print("usage: python -m homie_train_loco.export OLD.pt NEW.npz  (a TorchScript π_loco you trust)", file=sys.stderr)
        return 2
    module = torch.jit.load(args[0], map_location="cpu")
    save_weights(dict(module.state_dict()), Path(args[1]))
    print(args[1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
