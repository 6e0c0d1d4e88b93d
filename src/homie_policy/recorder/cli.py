"""`homie-record`: record a robot's demonstrations into a LeRobotDataset v3 folder."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from dataclasses import asdict
from pathlib import Path

from homie_cli.commands import console
from homie_cli.options import add_options, from_args
from homie_common.keys import check_id
from homie_common.profiles import load_profile
from homie_common.session import DEFAULT_ENDPOINT, SessionError, ShutdownSignal, ZenohOptions, add_zenoh_args, open_session
from homie_policy.recorder import videofile
from homie_policy.recorder.dataset import DatasetError
from homie_policy.recorder.episodes import SegmentConfig
from homie_policy.recorder.recorder import Recorder, RecorderConfig


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT, got {text!r}") from None
    return w, h


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="homie-record", description=__doc__)
    p.add_argument("--out", type=Path, required=True, help="dataset folder (created, or extended if it exists)")
    add_options(p, RecorderConfig)
    add_options(p, SegmentConfig)
    p.add_argument("--profile", default="g1", help="robot profile (default g1)")
    w, h = RecorderConfig.size
    p.add_argument("--size", type=_size, default=(w, h), metavar="WIDTHxHEIGHT",
                   help=f"stored image size (default {w}x{h})")
    p.add_argument("--duration", type=float, metavar="S", help="stop after this many seconds (default: until stopped)")
    p.add_argument("--include-auto", action="store_true", help="also record while a policy (SOURCE_AUTO) drives")
    p.add_argument("--json", type=Path, metavar="FILE", help="write what was recorded as JSON on exit")
    add_zenoh_args(p, role_default=DEFAULT_ENDPOINT)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s", stream=sys.stderr)
    modes = ("teleop", "auto") if args.include_auto else ("teleop",)
    try:
        cfg = from_args(RecorderConfig, args, size=args.size, segment=from_args(SegmentConfig, args, modes=modes))
        check_id("robot", cfg.robot)
        videofile.codec(cfg.video_codec)
        profile = load_profile(args.profile)
        shutdown = ShutdownSignal().install()
        session = open_session(ZenohOptions.from_args(args, default_connect=DEFAULT_ENDPOINT))
    except (SessionError, ValueError) as exc:
        print(f"homie-record: error: {exc}", file=sys.stderr)
        return 2
    recorder = None
    try:
        recorder = Recorder(cfg, profile, session, args.out)
        logging.getLogger("homie.record").info("recording %s into %s (%d episodes there), task %r",
                                               cfg.robot, args.out, len(recorder.writer.episodes), cfg.task)
        stats = recorder.run(shutdown.event, args.duration)
    except (DatasetError, ValueError) as exc:
        print(f"homie-record: error: {exc}", file=sys.stderr)
        return 2
    finally:
        if recorder is not None:
            recorder.close()
        session.close()
    skipped = ", ".join(f"{k} {v}" for k, v in stats.skipped.items() if v) or "none"
    logging.getLogger("homie.record").info(
        "saved %d episodes (%d frames); driving ticks not recorded: %s; episodes dropped as too short %d, cut at gaps "
        "%d; driven stretches not recorded at all %d", stats.saved_episodes, stats.saved_frames, skipped,
        stats.dropped_short, stats.cut_at_gaps, stats.unrecorded_stretches)
    if args.json:
        args.json.write_text(json.dumps({**asdict(stats), "total_episodes": len(recorder.writer.episodes)},
                                              indent=2))
    if not stats.robot_seen:
        print(f"homie-record: error: no state from robot {cfg.robot!r} arrived (is homie-robot running, "
              "and --connect pointing at it?); nothing was recorded", file=sys.stderr)
        return 1
    return 0


entry = console(main)  # the console script: exits as soon as main returns (homie_cli.commands.exit_now)

if __name__ == "__main__":
    sys.exit(main())
