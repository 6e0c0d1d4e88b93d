"""Run-time control of a running `homie-linkemu up` through a Unix socket.

One JSON object per connection each way: {"cmd": "cut", "on": true} -> {"ok": true, ...}.
A socket (not signals) so commands carry arguments and get an answer or an error back.
"""

from __future__ import annotations

import json
import os
import socket
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .emulator import LinkEmulator
from .profiles import get_profile, profile_from_dict

MAX_MESSAGE = 64 * 1024
Handler = Callable[[dict[str, Any]], dict[str, Any]]


class ControlError(RuntimeError):
    """The emulator could not be reached or refused the command."""


def _recv_all(conn: socket.socket) -> bytes:
    chunks: list[bytes] = []
    size = 0
    while True:
        chunk = conn.recv(4096)
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)
        size += len(chunk)
        if size > MAX_MESSAGE:
            raise ControlError("control message too large")


def handle(link: LinkEmulator, req: dict[str, Any], on_shutdown: Callable[[], None]) -> dict[str, Any]:
    """Apply one request to `link`; every answer carries the current status."""
    cmd = req.get("cmd")
    direction = req.get("direction")
    if cmd == "cut":
        link.cut(bool(req.get("on", True)), direction)
    elif cmd == "profile":
        base = get_profile(req["name"]) if req.get("name") else None
        changes = req.get("fields") or {}
        if base is None:
            profile = profile_from_dict(changes)
        else:
            profile = base.with_changes(**changes) if changes else base
        link.set_profile(profile, direction)
    elif cmd == "shutdown":
        on_shutdown()
    elif cmd not in ("status", "stats"):
        raise ValueError(f"unknown command {cmd!r}")
    return status(link)


def status(link: LinkEmulator) -> dict[str, Any]:
    n = link.names
    return {
        "pid": os.getpid(),
        "prefix": n.prefix,
        "namespaces": {"cockpit": n.cockpit_ns, "robot": n.robot_ns},
        "addresses": {"cockpit": n.cockpit_addr, "robot": n.robot_addr},
        "profiles": {d: p.as_dict() for d, p in link.profiles().items()},
        "cut": link.cuts(),
        "stats": link.stats().as_dict(),
    }


class ControlServer:
    """Serves `handler` on a Unix stream socket from a daemon thread until `close()`."""

    def __init__(self, path: Path, handler: Handler) -> None:
        self.path = path
        self._handler = handler
        path.unlink(missing_ok=True)
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock.bind(str(path))
        os.chmod(path, 0o600)
        self._sock.listen(8)
        self._sock.settimeout(0.2)
        self._closed = False
        self._thread = threading.Thread(target=self._serve, name="linkemu-control", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._closed:
            try:
                conn, _ = self._sock.accept()
            except (TimeoutError, socket.timeout):
                continue
            except OSError:
                return
            with conn:
                conn.settimeout(2.0)
                try:
                    req = json.loads(_recv_all(conn) or b"{}")
                    reply = {"ok": True, **self._handler(req)}
                except Exception as exc:  # the client shows it; the emulator keeps running
                    reply = {"ok": False, "error": f"{type(exc).__name__}: {exc}"}
                try:
                    conn.sendall(json.dumps(reply).encode())
                except OSError:
                    pass

    def close(self) -> None:
        self._closed = True
        self._thread.join(1.0)
        self._sock.close()
        self.path.unlink(missing_ok=True)


def request(path: Path, req: dict[str, Any], timeout: float = 5.0) -> dict[str, Any]:
    """Send one request, return the reply; ControlError when no emulator answers or it refuses."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(timeout)
        try:
            s.connect(str(path))
        except (FileNotFoundError, ConnectionRefusedError):
            raise ControlError(f"no link emulator is listening on {path} (is `homie-linkemu up` running?)") from None
        s.sendall(json.dumps(req).encode())
        s.shutdown(socket.SHUT_WR)
        raw = _recv_all(s)
    reply = json.loads(raw) if raw else {"ok": False, "error": "empty reply"}
    if not reply.get("ok"):
        raise ControlError(reply.get("error", "command failed"))
    return reply
