"""Named network namespaces through iproute2, and running Python code inside one.

`ip netns` is used (not raw unshare) so the namespaces are the ones users already know
how to inspect: `ip netns list`, `ip netns exec NAME ...`.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TypeVar

NETNS_DIR = Path("/run/netns")
CLONE_NEWNET = 0x40000000

T = TypeVar("T")


class NetnsError(RuntimeError):
    """An `ip` command failed; the message has the command and its stderr."""


def ip(*args: str, netns: str | None = None, check: bool = True) -> subprocess.CompletedProcess[str]:
    """Run `ip [-n NETNS] ARGS...`; raise NetnsError with ip's own message on failure."""
    argv = ["ip", *(["-n", netns] if netns else []), *args]
    try:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=10)
    except FileNotFoundError:
        raise NetnsError("iproute2 `ip` is not installed") from None
    if check and done.returncode != 0:
        raise NetnsError(f"{' '.join(argv)}: {done.stderr.strip() or f'exit {done.returncode}'}")
    return done


def exists(name: str) -> bool:
    return (NETNS_DIR / name).exists()


def names() -> list[str]:
    """Names in `ip netns list` (first word of each line)."""
    out = ip("netns", "list").stdout
    return [line.split()[0] for line in out.splitlines() if line.strip()]


def add(name: str) -> None:
    ip("netns", "add", name)


def delete(name: str) -> bool:
    """Delete if present; True when something was deleted."""
    if not exists(name):
        return False
    ip("netns", "delete", name)
    return True


def exec_argv(name: str, argv: Sequence[str]) -> list[str]:
    """The argv that runs `argv` inside `name` (ip execs it: the pid is the command's)."""
    return ["ip", "netns", "exec", name, *argv]


def _setns(fd: int) -> None:
    if hasattr(os, "setns"):  # Python >= 3.12
        os.setns(fd, CLONE_NEWNET)
        return
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.setns(fd, CLONE_NEWNET) != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"setns: {os.strerror(err)}")


def call_in(name: str, fn: Callable[[], T]) -> T:
    """Run `fn()` on a fresh thread that has joined namespace `name`, return its result.

    setns() for a network namespace changes only the calling thread, so the caller (and
    every other thread) stays where it was; anything `fn` creates (a TUN device, a
    socket) belongs to `name` for its whole life.
    """
    box: dict[str, object] = {}

    def body() -> None:
        try:
            fd = os.open(NETNS_DIR / name, os.O_RDONLY | os.O_CLOEXEC)
            try:
                _setns(fd)
            finally:
                os.close(fd)
            box["value"] = fn()
        except BaseException as exc:  # handed to the caller's thread
            box["error"] = exc

    t = threading.Thread(target=body, name=f"netns-{name}", daemon=True)
    t.start()
    t.join()
    if "error" in box:
        raise box["error"]  # type: ignore[misc]
    return box["value"]  # type: ignore[return-value]
