"""The collector's and evaluator's processes go when it goes: on SIGTERM through its own
way out, and on a kill -9 by the death signal each child asked the kernel for."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

from tests import reaper
from tests.timing import scaled

STACK = """
import sys, time
from pathlib import Path
from homie_policy.simstack import SimStack
with SimStack("pick-place", Path(sys.argv[1]), 0) as stack:
    child = stack.spawn("sleeper", ["sleep", "120"])
    print(child.pid, flush=True)
    time.sleep(120)
"""


def gone(pid: int, timeout: float) -> bool:
    """The process ended (gone, or a zombie nobody has reaped yet) within `timeout`."""
    end = time.monotonic() + scaled(timeout)
    while time.monotonic() < end:
        status = Path(f"/proc/{pid}/status")
        try:
            if "State:\tZ" in status.read_text():
                return True
        except (FileNotFoundError, ProcessLookupError):
            return True
        time.sleep(0.05)
    return False


def start(tmp_path: Path) -> tuple[subprocess.Popen, int]:
    p = reaper.spawn([sys.executable, "-c", STACK, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    return p, int(p.stdout.readline())


def test_sigterm_stops_the_stack_and_its_processes(tmp_path):
    parent, child = start(tmp_path)
    parent.send_signal(signal.SIGTERM)
    assert parent.wait(timeout=scaled(30)) == 128 + signal.SIGTERM
    assert gone(child, 5)


def test_a_killed_stack_takes_its_processes_with_it(tmp_path):
    parent, child = start(tmp_path)
    parent.kill()
    parent.wait(timeout=scaled(10))
    assert gone(child, 5)


class Stubborn:
    """A child that ignores SIGINT: each wait spends its whole timeout on the fake clock, then times out."""

    def __init__(self, clock: list[float]) -> None:
        self.clock, self.waits, self.killed, self.signals = clock, [], False, []

    def poll(self):
        return -9 if self.killed else None

    def send_signal(self, sig) -> None:
        self.signals.append(sig)

    def wait(self, timeout=None):
        if self.killed:
            return -9
        self.waits.append(timeout)
        self.clock[0] += timeout
        raise subprocess.TimeoutExpired("stubborn", timeout)

    def kill(self) -> None:
        self.killed = True


def test_children_that_ignore_the_interrupt_share_one_deadline_then_are_killed(tmp_path, monkeypatch):
    from homie_policy import simstack

    clock = [100.0]
    monkeypatch.setattr(simstack.time, "monotonic", lambda: clock[0])
    stack = simstack.SimStack("pick-place", tmp_path, 0)
    stack.procs = [Stubborn(clock) for _ in range(3)]
    children = list(stack.procs)
    stack.close()
    assert all(c.signals == [signal.SIGINT] and c.killed for c in children)
    assert [c.waits[0] for c in children] == [simstack.STOP_S, 0.0, 0.0]  # not 20 s each in turn
    assert clock[0] - 100.0 == simstack.STOP_S and stack.procs == []
