"""`homie-cockpit lease status|acquire|release|transfer|engage|damp|reset|standup`: the lease by hand.

`reset` starts a simulated task scene's next episode (`--seed N` for a given layout);
`standup` stands a simulated robot up after a fall or an e-stop. Like release, transfer
and engage they are the holder's, proven with the lease secret.

`acquire` keeps the lease until Ctrl-C by sending packets with no VALID group (the robot
keeps every target), which also keeps other cockpits off the robot; the others act once
on behalf of `--source-id` (the holder's id, shown in the cockpit's status line).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from homie_drive.config import random_source_id
from homie_drive.frame import TeleopFrame
from homie_drive.lease_client import LeaseError, acquire, lease_request
from homie_drive.packets import PacketBuilder
from homie_common import qos
from homie_common.keys import RobotKeys, check_id, source_instance
from homie_common.lease import SECRET_BYTES, LeaseRequest
from homie_common.profiles import load_profile
from homie_common.rate import RateLoop
from homie_common.session import DEFAULT_ENDPOINT, SessionError, ShutdownSignal, ZenohOptions, add_zenoh_args, open_session


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="homie-cockpit lease", description="Inspect or change a robot's lease.")
    p.add_argument("op", choices=("status", "acquire", "release", "transfer", "engage", "damp", "reset", "standup"))
    p.add_argument("--robot", default="g1a")
    p.add_argument("--source-id", type=int, help="act as this source (release/transfer/engage/damp: the holder's id)")
    p.add_argument("--to", type=int, help="transfer: the source id to hand the lease to")
    p.add_argument("--secret", metavar="HEX",
                   help="release/transfer/engage/reset/standup: the lease secret `lease acquire` printed (the holder's proof)")
    p.add_argument("--seed", type=int, help="reset: the new episode's layout (default: the next seed)")
    p.add_argument("--name", default="lease-cli")
    p.add_argument("--wait", type=float, default=5.0, help="seconds to wait for the robot (default 5)")
    add_zenoh_args(p, role_default=DEFAULT_ENDPOINT)
    return p


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    try:
        check_id("robot", args.robot)
        if args.op in ("release", "transfer", "engage", "damp", "reset", "standup") and args.source_id is None:
            raise ValueError(f"lease {args.op} needs --source-id (the holder's id)")
        if args.op == "transfer" and args.to is None:
            raise ValueError("lease transfer needs --to ID")
        secret = _secret(args.secret)
        if args.op in ("release", "transfer", "engage", "reset", "standup") and secret is None:
            raise ValueError(f"lease {args.op} needs --secret HEX: the one `homie-cockpit lease acquire` printed")
        zopts = ZenohOptions.from_args(args, default_connect=DEFAULT_ENDPOINT)
        shutdown = ShutdownSignal().install()
        session = open_session(zopts)
    except (SessionError, ValueError) as exc:
        print(f"homie-cockpit lease: error: {exc}", file=sys.stderr)
        return 2
    keys = RobotKeys(args.robot)
    try:
        if args.op == "acquire":
            return _hold(session, keys, args, shutdown)
        source = args.source_id if args.source_id is not None else 0
        req = LeaseRequest(args.op, source, args.name, to=args.to, secret=secret, seed=args.seed)
        if args.op == "damp":
            reply = _damp(session, keys, req, args.wait, shutdown)
        else:
            reply = _ask(session, keys, req, args.wait, shutdown)
        if reply is None:
            print(f"homie-cockpit lease: error: no robot {args.robot!r} answered on {keys.lease}", file=sys.stderr)
            return 3
        print(json.dumps({"ok": reply.ok, "holder": reply.holder, "holder_name": reply.holder_name,
                          "epoch": reply.epoch, "reason": reply.reason}))
        return 0 if reply.ok else 1
    finally:
        session.close()


def _hold(session, keys: RobotKeys, args, shutdown: ShutdownSignal) -> int:
    source = args.source_id if args.source_id is not None else random_source_id()
    token = session.liveliness().declare_token(keys.alive("cockpit", source_instance(source)))
    try:
        reply = acquire(session, keys, source, args.name, args.wait, shutdown.event)
    except LeaseError as exc:
        print(f"homie-cockpit lease: error: {exc}", file=sys.stderr)
        token.undeclare()
        return 3
    print(f"holding the lease of {keys.robot} as source {source} (epoch {reply.epoch}, lease secret "
          f"{(reply.secret or b'').hex()}); Ctrl-C releases it", flush=True)
    builder = PacketBuilder(load_profile("g1"), source)
    builder.epoch, builder.key = reply.epoch, reply.secret  # tagged packets, as the robot wants them
    pub = qos.COMMAND.publisher(session, keys.cmd)
    loop = RateLoop(50.0, stop=shutdown.event)
    while loop.wait():
        pub.put(builder.build(TeleopFrame()))  # no VALID group: the robot keeps its targets
    lease_request(session, keys, LeaseRequest("release", source, args.name, secret=reply.secret), timeout=0.5)
    token.undeclare()
    return 0


def _ask(session, keys: RobotKeys, req: LeaseRequest, wait_s: float, shutdown: ShutdownSignal):
    """One request, asked again until the robot answers or `wait_s` is over: through a router the
    robot's queryable is known a moment after the session opens, and a first get finds nobody."""
    deadline = time.monotonic() + wait_s
    while True:
        reply = lease_request(session, keys, req, timeout=max(0.1, min(1.0, deadline - time.monotonic())))
        if reply is not None or time.monotonic() >= deadline or shutdown.is_set():
            return reply
        shutdown.wait(0.1)


def _damp(session, keys: RobotKeys, req: LeaseRequest, wait_s: float, shutdown: ShutdownSignal):
    """Damp as a source the robot can see: declare our token, then ask until the robot has seen it."""
    token = session.liveliness().declare_token(keys.alive("cockpit", source_instance(req.source_id)))
    try:
        deadline = time.monotonic() + wait_s
        reply = None
        while not shutdown.is_set():
            reply = lease_request(session, keys, req, timeout=min(1.0, wait_s))
            if reply is not None and (reply.ok or "liveliness" not in (reply.reason or "")):
                return reply
            if time.monotonic() > deadline:
                return reply
            shutdown.wait(0.05)
        return reply
    finally:
        token.undeclare()


def _secret(text: str | None) -> bytes | None:
    if text is None:
        return None
    try:
        secret = bytes.fromhex(text)
    except ValueError:
        raise ValueError("--secret must be hexadecimal, as `lease acquire` prints it") from None
    if len(secret) != SECRET_BYTES:
        raise ValueError(f"--secret must be {SECRET_BYTES} bytes ({2 * SECRET_BYTES} hex digits)")
    return secret
