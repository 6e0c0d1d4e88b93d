"""Drive udp_probe.py inside the emulator's namespaces and hand back its JSON.

Every probe process is tracked by tests/reaper.py; the waits (ping's wait for late replies,
the sink's idle time, the timeouts) are scaled for the machine."""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

from homie_linkemu import LinkNames, netns
from tests import reaper
from tests.timing import scaled

SCRIPT = str(Path(__file__).with_name("udp_probe.py"))
PORT = 9500
UDP_IP_OVERHEAD = 28  # IPv4 + UDP headers: what the rate cap counts on top of the payload


class Attached:
    """Runs probes in the namespaces of a link this process does not own (a CLI `up`)."""

    def __init__(self, names: LinkNames) -> None:
        self.names = names
        self._procs: list[subprocess.Popen[str]] = []

    def run_in(self, ns: str, argv: list[str], **popen_kw: Any) -> subprocess.Popen[str]:
        popen_kw.pop("start_new_session", None)
        proc = reaper.spawn(netns.exec_argv(self.names.ns(ns), argv), **popen_kw)
        self._procs.append(proc)
        return proc

    def close(self) -> None:
        for proc in self._procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()


Link = Any  # a LinkEmulator or an Attached: anything with .names and .run_in


def _argv(mode: str, *args: object) -> list[str]:
    return [sys.executable, SCRIPT, mode, *map(str, args)]


def _run_in(link: Link, ns: str, argv: list[str], **popen_kw: Any) -> subprocess.Popen[str]:
    """`link.run_in`, in a session of its own and tracked, whoever owns the link."""
    return reaper.track(link.run_in(ns, argv, start_new_session=True, **popen_kw))


def start_server(link: Link, ns: str, mode: str, *args: object) -> subprocess.Popen[str]:
    """Start echo/sink in `ns` and wait until it has bound its socket."""
    proc = _run_in(link, ns, _argv(mode, *args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline() if proc.stdout else ""
    if line.strip() != "ready":
        proc.kill()
        raise RuntimeError(f"{mode} in {ns} did not start: {line!r} {proc.stderr.read() if proc.stderr else ''}")
    return proc


def finish(proc: subprocess.Popen[str], timeout: float = 20) -> dict[str, Any]:
    out, err = proc.communicate(timeout=scaled(timeout))
    if proc.returncode != 0:
        raise RuntimeError(f"probe failed (rc {proc.returncode}): {err}")
    return json.loads(out)


def run_client(link: Link, ns: str, mode: str, *args: object, timeout: float = 30) -> dict[str, Any]:
    proc = _run_in(link, ns, _argv(mode, *args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return finish(proc, timeout)


def echo_server(link: Link, ns: str = "robot", port: int = PORT) -> subprocess.Popen[str]:
    return start_server(link, ns, "echo", "--bind", f"{link.names.addr(ns)}:{port}")


def ping(link: Link, count: int, interval: float, *, frm: str = "cockpit", to: str = "robot",
         port: int = PORT, size: int = 64, wait: float = 0.5) -> dict[str, Any]:
    return run_client(link, frm, "ping", "--to", f"{link.names.addr(to)}:{port}", "--count", count,
                      "--interval", interval, "--size", size, "--wait", scaled(wait))


def one_way(link: Link, count: int, interval: float, *, frm: str = "cockpit", to: str = "robot",
            port: int = PORT + 1, size: int = 64, idle: float = 0.5) -> dict[str, Any]:
    """blast from `frm`, sink in `to`: the sink's record of what arrived."""
    sink = start_server(link, to, "sink", "--bind", f"{link.names.addr(to)}:{port}", "--idle", scaled(idle))
    try:
        run_client(link, frm, "blast", "--to", f"{link.names.addr(to)}:{port}", "--count", count,
                   "--interval", interval, "--size", size)
        return finish(sink)
    finally:
        if sink.poll() is None:
            sink.kill()


def median(values: list[float]) -> float:
    return statistics.median(values) if values else float("nan")


def rtts(result: dict[str, Any]) -> list[float]:
    return [rtt for _seq, rtt in result["replies"]]


def throughput_mbit(result: dict[str, Any], size: int, on_wire: bool = False) -> float:
    """Payload (or IP, with on_wire) rate between the first and last arrival."""
    n, span = result["count"], result["span_s"]
    per = size + (UDP_IP_OVERHEAD if on_wire else 0)
    return (n - 1) * per * 8 / span / 1e6 if n > 1 and span > 0 else 0.0
