"""`homie-train-auto` (behaviour cloning on a recorded dataset) and `homie-policy` (let the
trained π_auto drive a robot as a SOURCE_AUTO lease holder)."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import numpy as np

from homie_cli.commands import Subcommand, console, dispatch, program_parser
from homie_cli.options import add_options, from_args
from homie_policy.auto.config import PolicyDriveConfig
from homie_common.session import DEFAULT_ENDPOINT, SessionError, ShutdownSignal, ZenohOptions, add_zenoh_args, open_session


def train_main(argv: list[str] | None = None) -> int:
    from homie_policy.auto.train import TrainConfig, train

    p = argparse.ArgumentParser(prog="homie-train-auto", description="train π_auto on a homie-record dataset")
    p.add_argument("--dataset", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True, help="checkpoint folder (policy.pt, loss.csv, loss.png)")
    add_options(p, TrainConfig)
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    try:
        cfg = from_args(TrainConfig, a)
        summary = train(a.dataset, a.out, cfg, progress=not a.no_progress)
    except (OSError, ValueError, KeyError) as exc:
        print(f"homie-train-auto: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2))
    return 0


SUBCOMMANDS = {
    "collect": Subcommand("record N expert demonstrations of a task scene, unattended", "homie_policy.collect:main"),
    "eval": Subcommand("run π_auto alone on N unseen layouts of a task scene: success rate, failures",
                       "homie_policy.evaluate:main"),
}


def policy_main(argv: list[str] | None = None) -> int:
    return dispatch(sys.argv[1:] if argv is None else argv, SUBCOMMANDS, policy_run)


def policy_run(argv: list[str]) -> int:
    p = program_parser("homie-policy", "π_auto drives the robot (an operator may take over)", SUBCOMMANDS)
    p.add_argument("--checkpoint", type=Path, required=True)
    add_options(p, PolicyDriveConfig)
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument("--reset-scene", type=int, metavar="SEED",
                   help="a simulated task scene: once holding the lease, start a new episode laid out for SEED "
                        "(-1: the next seed)")
    p.add_argument("--ensemble-k", type=float, metavar="K",
                   help="temporal ensembling: chunk i (0 the newest) weighs exp(K i); negative favours the newest, "
                        "-10 plays the newest chunk alone (default: driver.py's ENSEMBLE_K, older chunks weigh more)")
    p.add_argument("--json", type=Path, metavar="FILE")
    add_zenoh_args(p, role_default=DEFAULT_ENDPOINT)
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s", stream=sys.stderr)
    from homie_drive.driver import Driver
    from homie_drive.lease_client import LeaseError
    from homie_common.profiles import load_profile
    from homie_policy.auto.driver import PolicyInput

    try:
        cfg = from_args(PolicyDriveConfig, a)
        profile = load_profile(cfg.profile)
        shutdown = ShutdownSignal().install()
        zopts = ZenohOptions.from_args(a, default_connect=DEFAULT_ENDPOINT)
        session = open_session(zopts)
    except (SessionError, ValueError) as exc:
        print(f"homie-policy: error: {exc}", file=sys.stderr)
        return 2
    device = cockpit = None
    try:
        device = PolicyInput(a.checkpoint, session, cfg.robot, profile,
                             **({} if a.ensemble_k is None else {"ensemble_k": a.ensemble_k}))
        cockpit = Driver(cfg, profile, _Timed(device, a.duration), session, shutdown,
                         open_session=lambda: open_session(zopts.second_session()))
        cockpit.on_moved.append(lambda fresh: device.attach(fresh, cfg.robot))
        cockpit.take_control()
        if a.reset_scene is not None:
            reply = cockpit.reset_scene(None if a.reset_scene < 0 else a.reset_scene)
            if reply is None or not reply.ok:
                raise ValueError(f"scene reset refused: {'no answer' if reply is None else reply.reason}")
        stats = cockpit.run()
    except (LeaseError, ValueError, OSError) as exc:
        print(f"homie-policy: error: {exc}", file=sys.stderr)
        return 3 if isinstance(exc, LeaseError) else 2
    finally:
        if device is not None:
            device.close()  # idempotent: the sender loop closes it too
        if cockpit is not None:
            cockpit.close()
        session.close()
    if a.json:
        a.json.write_text(json.dumps({**stats.to_dict(), "inferences": device.inferences,
                                      "inference_ms": _percentiles(device.infer_ms),
                                      "inference_overruns": device.overruns,
                                      "image_age_ms": _percentiles(device.image_age_ms),
                                      "command_path": cockpit.stages.summary()}, indent=2))
    return 0


def _percentiles(values: list[float]) -> dict:
    v = values or [float("nan")]  # none at all: NaN, not a made-up 0
    return {"p50": float(np.median(v)), "p99": float(np.percentile(v, 99))}


class _Timed:
    """The policy input, ended after `duration` seconds (None: until Ctrl-C)."""

    def __init__(self, inner, duration: float | None) -> None:
        self.inner, self.duration, self.name = inner, duration, inner.name

    def start(self) -> None:
        self.inner.start()

    def read(self, t: float):
        return None if self.duration is not None and t >= self.duration else self.inner.read(t)

    def close(self) -> None:
        self.inner.close()

policy_entry = console(policy_main)  # the console script: exits as soon as policy_main returns (homie_cli.commands.exit_now)
