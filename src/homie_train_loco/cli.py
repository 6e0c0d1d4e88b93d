"""`homie-train-loco --config FILE [--resume STATE | --init STATE]`: train π_loco with HOMIE's recipe."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .config import CONFIGS_DIR, load_config
from .trainer import Trainer


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="homie-train-loco", description=__doc__)
    shipped = ", ".join(sorted(f.stem for f in CONFIGS_DIR.glob("*.toml")))
    p.add_argument("--config", help=f"training TOML: a file, or a shipped config by name ({shipped})")
    p.add_argument("--resume", type=Path, metavar="STATE", help="state.pt to continue from (exactly)")
    p.add_argument("--init", type=Path, metavar="STATE", help="with --config: a new run from this state's networks "
                   "(inputs the config's profile adds start at zero weight; the optimizers' moments, learning rate and "
                   "iteration carry over; the envs start fresh)")
    p.add_argument("--out", type=Path, help="output folder (default: the config's run.out_dir)")
    p.add_argument("--iterations", type=int, help="stop at this iteration count (default: the config's)")
    p.add_argument("--export", type=Path, metavar="NPZ", help="with --resume: only export the policy (weights + profile) and exit")
    p.add_argument("--no-progress", action="store_true")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not args.config and not args.resume:
        print("homie-train-loco: error: give --config, --resume, or both", file=sys.stderr)
        return 2
    try:
        cfg = load_config(args.config) if args.config else None
    except (OSError, ValueError) as exc:
        print(f"homie-train-loco: error: {exc}", file=sys.stderr)
        return 2
    if cfg is not None and args.no_progress:
        cfg.run.progress = False
    if args.init and (args.resume or cfg is None):
        print("homie-train-loco: error: --init needs --config and no --resume", file=sys.stderr)
        return 2
    if args.init:
        trainer = Trainer.warm_start(args.init, cfg, args.out)
    elif args.resume:
        trainer = Trainer.resume(args.resume, args.out, cfg)
        if args.no_progress:
            trainer.cfg.run.progress = False
    else:
        trainer = Trainer(cfg, args.out or Path(cfg.run.out_dir))
    if args.export:
        print(trainer.export(args.export))
        return 0
    trainer.train(args.iterations)
    print(f"homie-train-loco: {trainer.iteration} iterations, {trainer.env_steps} env steps; "
          f"state in {trainer.out_dir / 'state.pt'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
