"""Survival of a π_loco checkpoint in the training env at fixed upper-body ratios: where falls come from.

`python -m homie_train_loco.survival --policy CKPT [--ratios 0 0.9 1] [--episodes 200]`

Why: eval-loco plays its 20 s episodes one at a time on the Menagerie G1 (about 3 s each
here); the training env runs hundreds at once, in about a minute. Without randomization,
pushes, observation noise or crouched starts, and with the curriculum held at one ratio,
it separates what the arms' range costs from everything else. It showed that iteration
3 800 fell mostly at ratio 1, above the 0.9 where its curriculum had stalled (docs/research-log.md).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .config import TrainConfig, load_config
from .rewards import DT

DEFAULT_CONFIG = Path(__file__).parent / "configs" / "g1.toml"


@dataclass
class Survival:
    ratio: float
    episodes: int
    survived: int
    falls: list[tuple[float, list[float]]] = field(default_factory=list)  # (s into the episode, command)

    @property
    def fraction(self) -> float:
        return self.survived / self.episodes


def plain_env_config(cfg: TrainConfig, ratio: float, episodes: int) -> TrainConfig:
    """The training env as an evaluation: one standing start per env, nothing random but the commands and arms."""
    cfg.env.num_envs = episodes
    cfg.env.crouch_start_fraction = 0.0
    cfg.randomization.enabled = False  # also no pushes and no observation noise
    cfg.curriculum.enabled = True
    cfg.curriculum.initial_ratio = ratio
    cfg.curriculum.threshold = float("inf")  # held at `ratio`
    return cfg


def survival(policy: Path, cfg: TrainConfig, ratio: float, episodes: int, seed: int = 11) -> Survival:
    """Run each env's first episode to its end (fall or time-out) with the policy's mean action."""
    from homie_robot.loco.policies import NpzPolicy
    from homie_robot.loco.profile import profile_for_checkpoint

    from .env import VecEnv

    beside = policy.with_suffix(".toml")
    if beside.is_file():  # the layout it was trained with (as the runner picks it), not today's config's
        cfg.sim.policy_profile = str(beside)
    net = NpzPolicy(policy, profile_for_checkpoint(policy, None))
    env = VecEnv(plain_env_config(cfg, ratio, episodes), np.random.default_rng(seed))
    ended = np.zeros(episodes, dtype=bool)
    out = Survival(ratio, episodes, 0)
    try:
        obs, _ = env.observe()
        for step in range(env.max_steps):
            command = env.command.copy()  # before the step: a reset replaces a fallen env's command
            action = net.batch(obs)
            r = env.step(action)
            obs = r.obs
            for i in np.flatnonzero(r.done & ~r.timeout & ~ended):
                out.falls.append(((step + 1) * DT, command[i].round(2).tolist()))
            ended |= r.done
    finally:
        env.close()
    out.survived = episodes - len(out.falls)
    return out


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m homie_train_loco.survival", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", type=Path, required=True, metavar="CKPT", help="weights (.npz) from homie-train-loco")
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="training TOML (default: configs/g1.toml)")
    p.add_argument("--ratios", type=float, nargs="+", default=[0.0, 0.9, 1.0])
    p.add_argument("--episodes", type=int, default=200, help="per ratio (default 200)")
    p.add_argument("--seed", type=int, default=11)
    return p


def main(argv: list[str] | None = None) -> int:
    from rich.progress import track

    args = build_parser().parse_args(argv)
    if not args.policy.is_file():
        print(f"survival: error: no policy at {args.policy}", file=sys.stderr)
        return 2
    if args.episodes < 1 or any(not 0.0 <= r <= 1.0 for r in args.ratios):
        print("survival: error: --episodes must be >= 1 and every ratio in [0, 1]", file=sys.stderr)
        return 2
    print("| upper-body ratio | survival (20 s) | falls: s into the episode, command [vx, vy, yaw, h] |")
    print("|---|---|---|")
    for ratio in track(args.ratios, description="ratios", transient=True):
        s = survival(args.policy, load_config(args.config), ratio, args.episodes, args.seed)
        shown = "; ".join(f"{t:.1f} s {c}" for t, c in s.falls[:4]) + (" ..." if len(s.falls) > 4 else "")
        print(f"| {ratio:.2f} | {100 * s.fraction:.1f} % ({s.survived} / {s.episodes}) | {shown} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
