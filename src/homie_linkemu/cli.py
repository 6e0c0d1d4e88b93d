"""`homie-linkemu`: bring an emulated Wi-Fi link up by hand and steer it while it runs.

    homie-linkemu up --profile wifi-good [--prefix hm] [--subnet 77]
    homie-linkemu cut on|off        homie-linkemu profile wifi-bad [--loss 10]
    homie-linkemu status [--json]   homie-linkemu down [--all]
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from typing import Any

from . import control, netns
from .emulator import TUN_NAME, LinkEmulator, remove_leftovers
from .names import LinkNames
from .profiles import PRESETS, LinkProfile, get_profile
from .rundir import PREFIX_RE, PrefixBusy, PrefixLock, RunDir, known_prefixes, owner_pid
from .zenoh_config import write_zenoh_config

DEFAULT_PREFIX = "hm"


def _rate(text: str) -> float | None:
    return None if text.lower() in ("none", "off", "0") else float(text)


def _add_profile_overrides(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("profile overrides (applied on top of the named profile)")
    keep = argparse.SUPPRESS  # absent from args unless given, so "--rate none" differs from no flag
    g.add_argument("--delay", type=float, metavar="MS", default=keep, help="one-way mean delay")
    g.add_argument("--jitter", type=float, metavar="MS", default=keep, help="uniform jitter, ± this")
    g.add_argument("--loss", type=float, metavar="PCT", default=keep, help="random loss in percent")
    g.add_argument("--rate", type=_rate, metavar="MBIT", default=keep, help="bandwidth cap in Mbit/s, or none")
    g.add_argument("--direction", default="both", choices=["both", "c2r", "r2c"], help="which direction (default both)")


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    table = {"delay": "delay_ms", "jitter": "jitter_ms", "loss": "loss_pct", "rate": "rate_mbit"}
    return {field: getattr(args, arg) for arg, field in table.items() if hasattr(args, arg)}


def _add_prefix(p: argparse.ArgumentParser) -> None:
    p.add_argument("--prefix", default=DEFAULT_PREFIX, help=f"namespace name prefix (default {DEFAULT_PREFIX})")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="homie-linkemu", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)

    up = sub.add_parser("up", help="create the namespaces and relay; run until Ctrl-C / SIGTERM")
    up.add_argument("--profile", default="wifi-good", help=f"one of {', '.join(PRESETS)} (default wifi-good)")
    _add_prefix(up)
    up.add_argument("--subnet", type=int, default=77, help="addresses 10.SUBNET.0.1/.2 (default 77)")
    up.add_argument("--seed", type=int, help="random seed for loss and jitter (default: random)")
    _add_profile_overrides(up)

    down = sub.add_parser("down", help="stop a running emulator or remove a crashed one's leftovers")
    _add_prefix(down)
    down.add_argument("--all", action="store_true", help="every prefix found under the run directory")

    cut = sub.add_parser("cut", help="blackhole the link (on) or heal it (off)")
    cut.add_argument("state", choices=["on", "off"])
    cut.add_argument("--direction", default="both", choices=["both", "c2r", "r2c"])
    _add_prefix(cut)

    prof = sub.add_parser("profile", help="switch the running link to another profile")
    prof.add_argument("name", help=f"one of {', '.join(PRESETS)}")
    _add_prefix(prof)
    _add_profile_overrides(prof)

    for name in ("status", "stats"):
        st = sub.add_parser(name, help="profiles, cut state and packet counters")
        _add_prefix(st)
        st.add_argument("--json", action="store_true")

    sub.add_parser("profiles", help="list the named profiles")
    return p


def _prefix_flag(prefix: str) -> str:
    return "" if prefix == DEFAULT_PREFIX else f" --prefix {prefix}"


def _print_banner(link: LinkEmulator, zcfg: str) -> None:
    n = link.names
    prof = next(iter(link.profiles().values()))
    flag = _prefix_flag(n.prefix)
    ep = f"tcp/{n.robot_addr}:7447"
    lines = [
        f"homie-linkemu: link '{n.prefix}' up, each direction: {prof.describe()}",
        f"  cockpit  netns {n.cockpit_ns:<14} {n.cockpit_addr}/24 dev {TUN_NAME}",
        f"  robot    netns {n.robot_ns:<14} {n.robot_addr}/24 dev {TUN_NAME}",
        "  relay    user-space, both directions (delay, jitter, loss, rate cap as a token bucket)",
    ]
    if link.stale_removed:
        lines.append(f"  removed stale namespaces: {', '.join(link.stale_removed)}")
    lines += [
        "run programs inside (Zenoh shared memory off, or large payloads bypass the link):",
        f"  ip netns exec {n.robot_ns} homie-robot --sim --listen {ep} --zenoh-config {zcfg}",
        f"  ip netns exec {n.cockpit_ns} homie-cockpit --connect {ep} --zenoh-config {zcfg} --input keyboard",
        "control:",
        f"  homie-linkemu cut on|off{flag}    homie-linkemu profile wifi-bad{flag}    homie-linkemu status{flag}",
        f"  Ctrl-C here, or homie-linkemu down{flag}, removes everything",
        "ready",
    ]
    print("\n".join(lines), flush=True)


def cmd_up(args: argparse.Namespace) -> int:
    profile = get_profile(args.profile)
    changes = _overrides(args)
    if changes:
        profile = profile.with_changes(**changes)
    stop = threading.Event()

    def on_signal(_signum: int, _frame: object) -> None:
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, on_signal)
    with LinkEmulator(profile, prefix=args.prefix, subnet=args.subnet, seed=args.seed) as link:
        zcfg = write_zenoh_config(link.rundir.zenoh_config)
        server = control.ControlServer(link.rundir.control, lambda req: control.handle(link, req, stop.set))
        try:
            _print_banner(link, str(zcfg))
            while not stop.wait(0.5):
                if not link.stats().relay_alive:
                    print("homie-linkemu: relay thread died, shutting down", file=sys.stderr)
                    return 1
        finally:
            server.close()
    print(f"homie-linkemu: link '{args.prefix}' removed", flush=True)
    return 0


def _down_one(prefix: str) -> str:
    pid = owner_pid(prefix)
    if pid is not None:
        try:
            control.request(RunDir.for_prefix(prefix).control, {"cmd": "shutdown"})
        except control.ControlError:
            raise PrefixBusy(prefix, pid) from None
        deadline = time.monotonic() + 10
        while owner_pid(prefix) is not None:
            if time.monotonic() > deadline:
                raise RuntimeError(f"prefix {prefix!r}: pid {pid} did not stop within 10 s")
            time.sleep(0.1)
        return f"{prefix}: stopped the running emulator (pid {pid})"
    lock = PrefixLock(prefix)
    lock.acquire()
    try:
        removed = remove_leftovers(LinkNames(prefix))
    finally:
        lock.release(remove=True)
    return f"{prefix}: removed {', '.join(removed)}" if removed else f"{prefix}: nothing to remove"


def cmd_down(args: argparse.Namespace) -> int:
    prefixes = sorted(set(known_prefixes()) | _prefixes_in_netns()) if args.all else [args.prefix]
    rc = 0
    for prefix in prefixes:
        try:
            print(_down_one(prefix))
        except (RuntimeError, OSError) as exc:
            print(f"homie-linkemu: {exc}", file=sys.stderr)
            rc = 1
    if not prefixes:
        print("nothing to remove")
    return rc


def _prefixes_in_netns() -> set[str]:
    """Prefixes that have both `P_cockpit` and `P_robot` namespaces."""
    names = set(netns.names())
    found = {n.removesuffix("_cockpit") for n in names if n.endswith("_cockpit")}
    return {p for p in found if f"{p}_robot" in names and PREFIX_RE.match(p)}


def _send(prefix: str, req: dict[str, Any]) -> dict[str, Any]:
    return control.request(RunDir.for_prefix(prefix).control, req)


def _show_status(reply: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(reply, indent=2))
        return
    print(f"link '{reply['prefix']}' (pid {reply['pid']}): {reply['namespaces']['cockpit']} {reply['addresses']['cockpit']}"
          f" <-> {reply['namespaces']['robot']} {reply['addresses']['robot']}")
    for d, prof in reply["profiles"].items():
        s = reply["stats"][d]
        dropped = ", ".join(f"{k} {v}" for k, v in sorted(s["dropped"].items())) or "none"
        cut = "  CUT" if reply["cut"][d] else ""
        print(f"  {d}: {LinkProfile(**prof).describe()}{cut}")
        print(f"    received {s['received']}, relayed {s['relayed']} ({s['relayed_bytes']} B), dropped: {dropped}")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "up":
            return cmd_up(args)
        if args.command == "down":
            return cmd_down(args)
        if args.command == "profiles":
            for name, prof in PRESETS.items():
                print(f"{name:<12} {prof.describe()}")
            return 0
        if args.command == "cut":
            reply = _send(args.prefix, {"cmd": "cut", "on": args.state == "on", "direction": args.direction})
        elif args.command == "profile":
            get_profile(args.name)
            reply = _send(args.prefix, {"cmd": "profile", "name": args.name, "fields": _overrides(args), "direction": args.direction})
        else:
            reply = _send(args.prefix, {"cmd": "status"})
        _show_status(reply, getattr(args, "json", False))
        return 0
    except (ValueError, RuntimeError, OSError) as exc:
        print(f"homie-linkemu: {exc}", file=sys.stderr)
        return 1

