"""`homie-cockpit robots [--json]`: the robots reachable now, found by name.

Every robot service, cockpit and camera holds a liveliness token
(`homie/<robot>/alive/<role>/<instance>`); one liveliness query for all of them lists who
is there, through peers or routers alike, without knowing anyone's address. Each robot's
own state message (one, within `--wait`) adds its mode, who holds its lease, and whether
it is simulated and how fast.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time

from homie_common.keys import ALIVE_ANYWHERE, RobotKeys, parse_alive
from homie_common.session import DEFAULT_ENDPOINT, SessionError, ZenohOptions, add_zenoh_args, open_session
from homie_common.state import RobotState


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="homie-cockpit robots", description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true", help="one JSON document instead of a table")
    p.add_argument("--wait", type=float, default=2.0, help="seconds to wait for answers and states (default 2)")
    add_zenoh_args(p, role_default=DEFAULT_ENDPOINT)
    return p


def discover(session, wait_s: float) -> dict[str, dict]:
    """{robot: {mode, lease_holder, lease_name, cockpits, cameras, rtf}} of what answers within `wait_s`."""
    found: dict[str, dict] = {}
    deadline = time.monotonic() + wait_s
    previous: frozenset[str] = frozenset()
    # Through a router the first query can come back empty, or with some robots only: asked
    # until a query adds no robot to what the last one found (or the wait is over).
    while time.monotonic() < deadline:
        for reply in session.liveliness().get(ALIVE_ANYWHERE, timeout=max(0.2, deadline - time.monotonic())):
            if reply.ok is None or (who := parse_alive(reply.ok.key_expr)) is None:
                continue
            robot, role, instance = who
            entry = found.setdefault(robot, {"robot_service": False, "cockpits": set(), "cameras": set()})
            if role == "robot":
                entry["robot_service"] = True
            elif role == "cockpit":
                entry["cockpits"].add(instance)
            elif role == "video":
                entry["cameras"].add(instance)
        seen = frozenset(r for r, e in found.items() if e["robot_service"])
        if seen and seen == previous:
            break
        previous = seen
        time.sleep(0.2)
    robots = {r: e for r, e in found.items() if e["robot_service"]}
    states: dict[str, RobotState] = {}
    lock = threading.Lock()

    def on_state(sample) -> None:
        try:
            s = RobotState.from_bytes(sample.payload.to_bytes())
        except ValueError:
            return
        with lock:
            states.setdefault(s.robot, s)

    subs = [session.declare_subscriber(RobotKeys(r).state, on_state) for r in robots]
    while time.monotonic() < deadline + 1.0 and len(states) < len(robots):
        time.sleep(0.05)
    for sub in subs:
        sub.undeclare()
    out = {}
    for r, e in sorted(robots.items()):
        s = states.get(r)
        out[r] = {"mode": s.mode if s else None, "reason": s.reason if s else None,
                  "lease_holder": s.lease_holder if s else None, "lease_name": (s.lease_name or None) if s else None,
                  "rtf": s.loop.get("rtf") if s else None,
                  "cockpits": sorted(e["cockpits"], key=lambda x: (len(x), x)), "cameras": sorted(e["cameras"])}
    return out


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    try:
        session = open_session(ZenohOptions.from_args(args, default_connect=DEFAULT_ENDPOINT))
    except SessionError as exc:
        print(f"homie-cockpit robots: error: {exc}", file=sys.stderr)
        return 2
    try:
        robots = discover(session, args.wait)
    finally:
        session.close()
    if args.json:
        print(json.dumps(robots, indent=2))
    elif not robots:
        print(f"no robot answered within {args.wait:g} s (is a homie-robot running, and --connect pointing at it "
              "or at its router?)", file=sys.stderr)
    else:
        for r, e in robots.items():
            holder = "free" if e["lease_holder"] is None else f"{e['lease_name'] or 'source'} ({e['lease_holder']})"
            sim = f", sim {e['rtf']:.2f}x" if e["rtf"] is not None else ""
            print(f"{r:12s} {e['mode'] or '?':15s} lease {holder}; video {', '.join(e['cameras']) or 'none'}{sim}")
    return 0 if robots else 1
