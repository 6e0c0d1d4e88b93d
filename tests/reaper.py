"""No test leaves a process behind, and nothing a test leaves keeps pytest from exiting.

A failed end-to-end test used to leave its `homie-robot` processes running, and pytest
then never exited. So every process a test starts goes through `spawn` (or `track`, for a
Popen made elsewhere, e.g. `LinkEmulator.run_in`): it gets its own session (its own
process group, `start_new_session=True`) and is remembered. When the test ends, passed,
failed or timed out (pytest-timeout's signal method fails the test, so teardown still
runs), the groups it started that are still there get SIGTERM, then SIGKILL after a
grace period; the whole group, so a grandchild goes too. The same runs at the end of the
session and, as a fallback, at interpreter exit. Zenoh sessions and the like register a
`closer`, called at the end of the test that opened them.

Last, pytest itself: a thread that is neither daemon nor joined, or a native call that
never returns, can block interpreter shutdown after the summary (the earlier hang: the
main thread in a futex wait). At unconfigure a C-level watchdog (faulthandler) is armed:
if the process is still alive `HOMIE_TEST_EXIT_GRACE_S` (default 30, scaled) later, it
dumps every thread's stack and exits with status 1. Threads still running at session end
are named in the summary.

HOMIE_TEST_KEEP_PROCS=1 keeps the processes for a look after a failure (the summary
lists their pids); tests/e2e/test_no_orphans.py uses it to show that its check sees a leak.

Loaded for the whole suite by tests/conftest.py; `-p tests.reaper` loads it elsewhere.
"""

from __future__ import annotations

import atexit
import faulthandler
import itertools
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

import pytest

from tests.timing import scaled, time_scale

GRACE_S = 3.0  # SIGTERM to SIGKILL; most homie processes exit in well under a second
KEEP_ENV = "HOMIE_TEST_KEEP_PROCS"
EXIT_GRACE_ENV = "HOMIE_TEST_EXIT_GRACE_S"

_seq = itertools.count()
_lock = threading.Lock()
_procs: dict[int, tuple[int, subprocess.Popen[Any], int | None]] = {}  # pid -> (seq, popen, pgid)
_closers: list[tuple[int, Callable[[], object]]] = []
_report = {"stopped": 0, "killed": 0, "closed": 0, "kept": [], "threads": []}


def keep() -> bool:
    return os.environ.get(KEEP_ENV, "") not in ("", "0")


def spawn(args: Any, **popen_kw: Any) -> subprocess.Popen[Any]:
    """subprocess.Popen in a new session, tracked until its test ends."""
    if popen_kw.get("start_new_session") is False or "process_group" in popen_kw:
        raise ValueError("tracked processes get their own session; do not pass start_new_session / process_group")
    popen_kw["start_new_session"] = True
    return track(subprocess.Popen(args, **popen_kw))


def track(p: subprocess.Popen[Any]) -> subprocess.Popen[Any]:
    """Remember `p`; its group is stopped with it only if `p` leads one (start_new_session)."""
    try:
        pgid = os.getpgid(p.pid)
    except ProcessLookupError:
        pgid = None
    with _lock:
        _procs[p.pid] = (next(_seq), p, pgid if pgid == p.pid else None)
    return p


def closer(fn: Callable[[], object]) -> None:
    """Call `fn` (idempotent: it may already have run) when the current test ends."""
    with _lock:
        _closers.append((next(_seq), fn))


def group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _gone(p: subprocess.Popen[Any], pgid: int | None) -> bool:
    if p.poll() is None:
        return False
    return pgid is None or not group_alive(pgid)


def _signal(p: subprocess.Popen[Any], pgid: int | None, sig: int) -> None:
    try:
        if pgid is not None:
            os.killpg(pgid, sig)
        elif p.poll() is None:
            p.send_signal(sig)
    except ProcessLookupError:
        pass


def stop(procs: Iterable[subprocess.Popen[Any]], grace: float | None = None) -> tuple[int, int]:
    """SIGTERM to each process's group, SIGKILL to those still there after `grace` (scaled
    GRACE_S by default). Returns (how many were running, how many needed SIGKILL)."""
    with _lock:
        items = [(p, _procs.get(p.pid, (0, p, None))[2]) for p in procs]
    running = [(p, g) for p, g in items if not _gone(p, g)]
    for p, g in running:
        _signal(p, g, signal.SIGTERM)
    deadline = time.monotonic() + (scaled(GRACE_S) if grace is None else grace)
    killed = 0
    for p, g in running:
        while not _gone(p, g) and time.monotonic() < deadline:
            time.sleep(0.02)
        if not _gone(p, g):
            _signal(p, g, signal.SIGKILL)
            killed += 1
    for p, g in running:
        try:
            p.wait(timeout=10)  # SIGKILL cannot be refused; only a process stuck in the kernel takes this long
        except subprocess.TimeoutExpired:
            pass
        end = time.monotonic() + 2.0
        while g is not None and group_alive(g) and time.monotonic() < end:
            time.sleep(0.02)  # a killed grandchild is reaped by init, not by us
    with _lock:
        for p, _ in items:
            _procs.pop(p.pid, None)
    return len(running), killed


def _finish(after: int = -1) -> None:
    """Stop the processes and run the closers registered after sequence number `after`."""
    with _lock:
        procs = [p for s, p, _ in _procs.values() if s > after]
        fns = [fn for s, fn in _closers if s > after]
        _closers[:] = [(s, fn) for s, fn in _closers if s <= after]
    for fn in reversed(fns):
        try:
            fn()
            _report["closed"] += 1
        except Exception:  # noqa: BLE001 - one failing close must not skip the rest
            pass
    if keep():
        alive = [p.pid for p in procs if p.poll() is None]
        _report["kept"] += alive
        with _lock:
            for p in procs:
                _procs.pop(p.pid, None)
        return
    running, killed = stop(procs)
    _report["stopped"] += running
    _report["killed"] += killed


@pytest.fixture(autouse=True)
def _reap_test_processes():
    """Teardown of every test (last, as the first autouse fixture): stop what it started."""
    with _lock:
        mark = next(_seq)
    yield
    _finish(after=mark)


def _scale_timeouts(config: pytest.Config, items: list[pytest.Item]) -> None:
    """pytest-timeout's per-test limit is a wait too: scale it like the others."""
    if not config.pluginmanager.hasplugin("timeout") or getattr(config, "_homie_timeouts_scaled", False):
        return  # (the hooks may be registered twice: as `-p tests.reaper` and through tests/conftest.py)
    config._homie_timeouts_scaled = True
    base = config.getoption("timeout", None)
    if base is None:
        base = os.environ.get("PYTEST_TIMEOUT") or config.getini("timeout") or 0
    for item in items:
        seconds, kwargs = float(base), {}
        m = item.get_closest_marker("timeout")
        if m is not None:
            kwargs = {k: v for k, v in m.kwargs.items() if k != "timeout"}
            seconds = float(m.args[0] if m.args else m.kwargs.get("timeout", base))
        if seconds > 0:
            item.add_marker(pytest.mark.timeout(seconds * time_scale(), **kwargs), append=False)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    _scale_timeouts(config, items)


def pytest_report_header(config: pytest.Config) -> str:
    return f"homie test waits scaled x{time_scale():.2f} (tests/timing.py)"


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    _finish()
    main = threading.main_thread()
    _report["threads"] = [t.name for t in threading.enumerate() if t is not main and not t.daemon and t.is_alive()]


def pytest_terminal_summary(terminalreporter: Any) -> None:
    r = _report
    if r["stopped"]:
        terminalreporter.write_line(f"reaper: stopped {r['stopped']} process group(s) tests left running "
                                    f"({r['killed']} needed SIGKILL)")
    if r["kept"]:
        terminalreporter.write_line(f"reaper: {KEEP_ENV} set, left running: pids {' '.join(map(str, r['kept']))}")
    if r["threads"]:
        terminalreporter.write_line(f"reaper: non-daemon threads still running: {', '.join(r['threads'])} "
                                    "(interpreter exit waits for them)")


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config: pytest.Config) -> None:
    grace = float(os.environ.get(EXIT_GRACE_ENV) or 30.0)
    if grace > 0:
        # A C thread: it fires even if shutdown hangs with the GIL held. Dumps the stacks, then _exit(1).
        faulthandler.dump_traceback_later(scaled(grace), exit=True, file=sys.__stderr__)


atexit.register(_finish)  # pytest died before sessionfinish, or a helper was used outside pytest


def _interrupt_on_sigterm(signum: int, frame: object) -> None:
    """A SIGTERM to pytest (a CI timeout, a `kill`) unwinds it like Ctrl-C: teardown and
    sessionfinish run and stop what the tests started, instead of leaving them behind."""
    raise KeyboardInterrupt(f"signal {signum}")


if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
    signal.signal(signal.SIGTERM, _interrupt_on_sigterm)
