"""`homie-video`: publish a camera (or the simulator's head camera) as JPEG over Zenoh."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from homie_cli.commands import console
from homie_cli.options import add_options, given
from homie_common.session import (
    DEFAULT_ENDPOINT, SessionError, ShutdownSignal, ZenohOptions, add_zenoh_args, open_session,
)
from homie_video.config import VideoConfig, parse_size
from homie_video.sources import SOURCES, SourceContext, SourceError, make_source, split_spec

log = logging.getLogger("homie.video")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="homie-video", description="Publish a robot camera as JPEG frames over Zenoh.")
    add_options(p, VideoConfig)
    p.add_argument("--size", default=f"{VideoConfig.width}x{VideoConfig.height}", metavar="WIDTHxHEIGHT",
                   help=f"image size (default {VideoConfig.width}x{VideoConfig.height})")
    p.epilog = f"sources: {' | '.join(SOURCES)}; v4l2 takes a device (v4l2:/dev/video0), realsense an optional serial"
    p.add_argument("--json", type=Path, metavar="FILE", help="write a JSON summary of what was published on exit")
    p.add_argument("-v", "--verbose", action="store_true")
    add_zenoh_args(p, role_default=DEFAULT_ENDPOINT)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(sys.argv[1:] if argv is None else argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    try:
        width, height = parse_size(args.size)
        cfg = VideoConfig(**given(VideoConfig, args), width=width, height=height)
        name, _ = split_spec(cfg.source)
        if name not in SOURCES:
            raise SourceError(f"unknown source {name!r} (available: {', '.join(SOURCES)})")
        zopts = ZenohOptions.from_args(args, default_connect=DEFAULT_ENDPOINT)
        shutdown = ShutdownSignal().install()
    except (SourceError, ValueError) as exc:
        print(f"homie-video: error: {exc}", file=sys.stderr)
        return 2
    try:
        session = open_session(zopts)
    except SessionError as exc:
        print(f"homie-video: error: {exc}", file=sys.stderr)
        return 2
    from homie_video.service import VideoService

    service = None
    try:
        ctx = SourceContext(cfg.robot, cfg.camera, cfg.width, cfg.height, cfg.fps, session)
        source = make_source(cfg.source, ctx)
        service = VideoService(cfg, source, session, shutdown)
        service.run()
    except SourceError as exc:
        print(f"homie-video: error: {exc}", file=sys.stderr)
        return 2
    finally:
        session.close()
    summary = service.summary()
    log.info(service.status_line())
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2))
    if service.error is not None:
        print(f"homie-video: error: {service.error}", file=sys.stderr)
        return 3
    return 0


entry = console(main)  # the console script: exits as soon as main returns (homie_cli.commands.exit_now)

if __name__ == "__main__":
    sys.exit(main())
