"""The one way a homie program opens Zenoh: explicit endpoints, always closed.

Zenoh 1.10 hangs on exit when a session with a callback subscriber is not closed
(docs/networking.md §1), so programs get their session from `open_session` inside a `with` block
and stop on SIGINT/SIGTERM through `ShutdownSignal`, never by dying mid-call.
"""

from __future__ import annotations

import argparse
import json
import signal
import threading
from dataclasses import dataclass, field, replace
from pathlib import Path

import zenoh

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


@dataclass
class ZenohOptions:
    """What the command line says about the Zenoh network."""

    connect: list[str] = field(default_factory=list)
    listen: list[str] = field(default_factory=list)
    config_file: Path | None = None
    scouting: bool = False
    listen_nowhere: bool = False  # no listen endpoint at all (not Zenoh's default of a random port)
    # "peer" (the default): processes that meet through a robot or a router also link to each
    # other directly (each listens on a random port, and gossip tells the others), so they go
    # on talking when what they connected to goes away. "client": only through what it connects
    # to, as a fleet behind homie-router should (its access list then sees every message).
    mode: str = "peer"

    @classmethod
    def from_args(
        cls, args: argparse.Namespace, *, default_connect: str | None = None, default_listen: str | None = None
    ) -> "ZenohOptions":
        """The flags; without flags or a config file, the program's default endpoint."""
        opts = cls(
            connect=list(args.connect or []),
            listen=list(args.listen or []),
            config_file=args.zenoh_config,
            scouting=args.scout,
            mode=getattr(args, "zenoh_mode", None) or "peer",
        )
        if opts.config_file is None:
            if not opts.connect and default_connect:
                opts.connect = [default_connect]
            # A robot told where to connect (a router, another robot) listens nowhere unless told:
            # a second robot on the host would otherwise collide on the default port.
            if not opts.listen and default_listen:
                if opts.connect:
                    opts.listen_nowhere = True
                else:
                    opts.listen = [default_listen]
        return opts

    def second_session(self) -> "ZenohOptions":
        """The same network for a second session of this process: it connects where the first
        does and listens nowhere (the first holds the listen port)."""
        return replace(self, listen=[], listen_nowhere=True)


def add_zenoh_args(parser: argparse.ArgumentParser, *, role_default: str) -> None:
    """Add --connect/--listen/--zenoh-config/--scout; `role_default` is shown in --help."""
    g = parser.add_argument_group("zenoh network")
    g.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help=f"endpoint to connect to, repeatable (default: {role_default})",
    )
    g.add_argument("--listen", action="append", metavar="ENDPOINT", help="endpoint to listen on, repeatable")
    g.add_argument("--zenoh-config", type=Path, metavar="FILE", help="Zenoh JSON5 config; flags override it")
    g.add_argument("--scout", action="store_true", help="enable multicast scouting (off by default: unreliable on Wi-Fi)")
    g.add_argument("--zenoh-mode", choices=("peer", "client"),
                   help="peer (default): also link directly to the processes met through --connect; client: talk "
                        "only through what --connect names (a fleet behind homie-router)")


class SessionError(RuntimeError):
    """A Zenoh session could not be opened; the message says why and what to do."""


def build_config(opts: ZenohOptions) -> zenoh.Config:
    if opts.config_file is not None:
        if not opts.config_file.is_file():
            raise SessionError(f"zenoh config {opts.config_file}: no such file")
        try:
            cfg = zenoh.Config.from_file(str(opts.config_file))
        except Exception as exc:  # zenoh raises ZError with the parser's message
            raise SessionError(f"zenoh config {opts.config_file}: {exc}") from exc
    else:
        cfg = zenoh.Config()
        cfg.insert_json5("mode", json.dumps(opts.mode))
    if opts.config_file is None or opts.scouting:
        cfg.insert_json5("scouting/multicast/enabled", json.dumps(opts.scouting))
    if opts.config_file is not None and opts.mode != "peer":
        cfg.insert_json5("mode", json.dumps(opts.mode))
    if opts.listen_nowhere or opts.mode == "client":
        cfg.insert_json5("listen/endpoints", "[]")
    for flag, endpoints in (("--connect", opts.connect), ("--listen", opts.listen)):
        if not endpoints:
            continue
        try:
            cfg.insert_json5(f"{flag[2:]}/endpoints", json.dumps(endpoints))
        except zenoh.ZError as exc:  # the message names the bad endpoint and the form it must have
            why = str(exc).split('msg: "', 1)[-1].split(" at /")[0].split('", location')[0]
            raise SessionError(f"{flag} {' '.join(endpoints)}: {why}") from None
    return cfg


def close_in_background(session: zenoh.Session) -> None:
    """Close a session without waiting: over a lossy link Zenoh's close took 7.7 s here."""
    threading.Thread(target=session.close, name="zenoh-close", daemon=True).start()


def open_session(opts: ZenohOptions) -> zenoh.Session:
    """Open a session, turning Zenoh's errors (port taken, bad endpoint) into SessionError."""
    cfg = build_config(opts)
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        text = str(exc)
        if "Address already in use" in text:
            where = ", ".join(opts.listen) or "the configured listen endpoint"
            raise SessionError(
                f"cannot listen on {where}: address already in use "
                "(another homie-robot running? pick another with --listen tcp/127.0.0.1:PORT)"
            ) from exc
        raise SessionError(f"cannot open zenoh session: {text.split(' at /')[0]}") from exc


class ShutdownSignal:
    """SIGINT/SIGTERM set an event that every loop waits on, so sessions close in `finally`."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signum: int | None = None

    def install(self) -> "ShutdownSignal":
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, _frame: object) -> None:
        self.signum = signum
        self.event.set()

    def is_set(self) -> bool:
        return self.event.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        return self.event.wait(timeout)

    def set(self) -> None:
        self.event.set()
