"""The π_loco this project trained itself (homie-train-loco) and ships: `homie-robot --sim` walks with it.

Ours, not HOMIE's checkpoint: a fresh install walks without anyone's non-commercial weights.
The profile (`policy.toml`) and the eval-loco scores (`eval.json`) sit beside it.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

SHIPPED_DIR = "checkpoints/homie_mj_g1"
NO_POLICY = "none"  # --policy none: no π_loco, legs hold the default pose (with the harness in sim)


def shipped_policy() -> Path:
    return Path(str(resources.files("homie_robot.loco").joinpath(f"{SHIPPED_DIR}/policy.npz")))


def resolve_policy(requested: str | None, backend: str, scene: str | None = None) -> str | None:
    """The checkpoint to run: what was asked for; if nothing was, ours for one simulated robot, else none.

    A real G1 never gets a simulation-trained policy unless someone names it. The handover's
    robots stand in the harness by default: it is rehearsed for robots at rest (rehearse.py),
    and the catch is about a centimetre wide, narrower than a balancing robot sways. A task
    scene's robot stands on π_loco: Squat Pick needs a real squat.
    """
    from homie_sim.tasks import TASKS

    if requested is not None:
        return None if requested.lower() == NO_POLICY else requested
    if backend != "sim" or (scene is not None and scene not in TASKS):
        return None
    path = shipped_policy()
    if not path.is_file():
        raise ValueError(f"the shipped π_loco is missing from the installed package ({path}): "
                         f"reinstall, or pass --policy CKPT or --policy {NO_POLICY}")
    return str(path)
