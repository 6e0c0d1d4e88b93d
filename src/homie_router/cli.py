"""`homie-router --listen ENDPOINT [--connect OTHER_ROUTER] [--zenoh-config FILE]`: a Zenoh router.

Peer to peer, each cockpit names its robot's address. Past a bench, robots on Wi-Fi and
cockpits on the wired LAN all connect to a router instead (`--connect` it, and each
listens nowhere), and two routers connected to each other bridge two networks. The
`zenohd` binary is one way to run a router; this is the same router from the Python
package homie already installs, with homie's flags.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import zenoh

from homie_cli.commands import console
from homie_common.session import ShutdownSignal

log = logging.getLogger("homie.router")
DEFAULT_LISTEN = "tcp/0.0.0.0:7447"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="homie-router", description=__doc__.splitlines()[0])
    p.add_argument("--listen", action="append", metavar="ENDPOINT", help=f"repeatable (default {DEFAULT_LISTEN})")
    p.add_argument("--connect", action="append", metavar="ENDPOINT", help="another router to bridge to, repeatable")
    p.add_argument("--zenoh-config", type=Path, metavar="FILE", help="a router config (JSON5); flags override it")
    return p


def router_config(args: argparse.Namespace) -> zenoh.Config:
    if args.zenoh_config is not None:
        if not args.zenoh_config.is_file():
            raise ValueError(f"zenoh config {args.zenoh_config}: no such file")
        cfg = zenoh.Config.from_file(str(args.zenoh_config))
    else:
        cfg = zenoh.Config()
        cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("mode", '"router"')
    listen = args.listen or ([] if args.zenoh_config else [DEFAULT_LISTEN])
    for key, endpoints in (("listen", listen), ("connect", args.connect or [])):
        if endpoints:
            try:
                cfg.insert_json5(f"{key}/endpoints", json.dumps(endpoints))
            except zenoh.ZError as exc:
                raise ValueError(f"--{key} {' '.join(endpoints)}: {exc}") from None
    return cfg


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s", stream=sys.stderr)
    try:
        cfg = router_config(args)
        shutdown = ShutdownSignal().install()
        session = zenoh.open(cfg)
    except (ValueError, zenoh.ZError) as exc:
        print(f"homie-router: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    log.info("router %s listening on %s%s", session.zid(), ", ".join(args.listen or [DEFAULT_LISTEN]),
             f", bridged to {', '.join(args.connect)}" if args.connect else "")
    try:
        shutdown.wait()
    finally:
        session.close()
    return 0


entry = console(main)

if __name__ == "__main__":
    sys.exit(main())
