"""Real homie processes for end-to-end tests, and a state recorder on its own Zenoh session.

Processes go through tests/reaper.py (stopped with their group when the test ends, however it
ends) and every wait here is scaled for the machine (tests/timing.py).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import zenoh

from homie_common.keys import RobotKeys
from homie_common.profiles import load_profile
from homie_common.session import ZenohOptions, open_session
from homie_common.state import RobotState
from tests import reaper
from tests.timing import scaled

BIN = Path(sys.executable).parent
_G1 = load_profile("g1")
_ARMS = [_G1.joint_names[i] for i in _G1.arm_idx]  # packet order: left arm, then right
ARM_JOINTS = {"left": _ARMS[:7], "right": _ARMS[7:]}


def console_script(name: str) -> str:
    path = BIN / name
    if not path.exists():
        raise RuntimeError(f"{name} is not installed in {BIN}: pip install -e .")
    return str(path)


class Proc:
    """A subprocess whose output goes to a log file the test can show on failure; tracked by the reaper."""

    def __init__(self, args: list[str], log: Path) -> None:
        self.args = args
        self.log_path = log
        self._log = open(log, "wb")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.p = reaper.spawn(args, stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)

    def output(self) -> str:
        if not self._log.closed:  # after stop() the log is closed and complete
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def terminate_and_time(self, sig: int = signal.SIGTERM, timeout: float = 10.0) -> float:
        """Send `sig`, return seconds until exit (raises if it does not exit in scaled `timeout`).

        Tests only check that it exits (and how); bench/bench_reaction.py reports how fast."""
        t = time.monotonic()
        self.p.send_signal(sig)
        self.p.wait(timeout=scaled(timeout))
        return time.monotonic() - t

    def wait(self, timeout: float) -> int:
        return self.p.wait(timeout=scaled(timeout))

    def stop(self) -> None:
        """SIGTERM, then SIGKILL after a grace period, to the process and its group."""
        reaper.stop([self.p])
        self._log.close()


def robot(port: int, log: Path, *extra: str, robot_id: str = "g1a") -> Proc:
    return Proc(
        [console_script("homie-robot"), "--sim", "--robot", robot_id, "--listen", f"tcp/127.0.0.1:{port}", *extra], log
    )


def cockpit(port: int, log: Path, *extra: str, robot_id: str = "g1a") -> Proc:
    return Proc(
        [console_script("homie-cockpit"), "--robot", robot_id, "--connect", f"tcp/127.0.0.1:{port}", *extra], log
    )


@contextmanager
def watched_robot(port: int, log: Path, *extra: str):
    """A `homie-robot --sim` and a recorder of its states, ready; both stopped however the block ends."""
    proc = robot(port, log, *extra)
    rec = StateRecorder(port)
    try:
        rec.wait_ready(proc)
        yield proc, rec
    finally:
        rec.close()
        proc.stop()


class StateRecorder:
    """Records every state message with its arrival time (wall clock, ns)."""

    def __init__(self, port: int, robot_id: str = "g1a", config_file: Path | None = None, mode: str = "peer") -> None:
        opts = ZenohOptions(config_file=config_file) if config_file else \
            ZenohOptions(connect=[f"tcp/127.0.0.1:{port}"], mode=mode)
        self.session = open_session(opts)
        self.states: list[tuple[int, RobotState]] = []
        self.joint_names: list[str] | None = None
        self._lock = threading.Lock()
        self._sub = self.session.declare_subscriber(RobotKeys(robot_id).state, self._on_state)
        reaper.closer(self.close)  # also closed if the test fails before its own close()

    def _on_state(self, sample: zenoh.Sample) -> None:
        s = RobotState.from_bytes(sample.payload.to_bytes())
        with self._lock:
            self.states.append((time.time_ns(), s))
            if s.joint_names is not None:
                self.joint_names = s.joint_names

    def snapshot(self) -> list[RobotState]:
        with self._lock:
            return [s for _, s in self.states]

    def latest(self) -> RobotState | None:
        with self._lock:
            return self.states[-1][1] if self.states else None

    def arm_pose(self) -> str:
        """The robot's measured arms as a script's `left_arm=... right_arm=...`: a script that
        starts there passes the engage gate wherever hold or home left the arms."""
        end = time.monotonic() + scaled(3.0)  # the robot names its joints once a second
        while (self.latest() is None or self.joint_names is None) and time.monotonic() < end:
            time.sleep(0.05)
        state, names = self.latest(), self.joint_names
        if state is None or names is None:
            raise AssertionError(f"no state with joint names in {scaled(3.0):.1f} s")
        q = np.asarray(state.q)
        side = [",".join(f"{q[names.index(n)]:.4f}" for n in ARM_JOINTS[s]) for s in ("left", "right")]
        return f"left_arm={side[0]} right_arm={side[1]}"

    def wait_ready(self, proc: "Proc", timeout: float = 30.0) -> RobotState:
        """The first state from `proc`'s robot; fails at once, with its output, if it exits."""
        timeout = scaled(timeout)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            s = self.latest()
            if s is not None:
                return s
            if proc.p.poll() is not None:
                raise AssertionError(f"robot exited with {proc.p.returncode}:\n{proc.output()}")
            time.sleep(0.02)
        raise AssertionError(f"robot published no state within {timeout:g} s:\n{proc.output()}")

    def wait_for(self, cond, timeout: float) -> RobotState | None:
        """The first latest state that meets `cond` within scaled `timeout`, else None."""
        end = time.monotonic() + scaled(timeout)
        while time.monotonic() < end:
            s = self.latest()
            if s is not None and cond(s):
                return s
            time.sleep(0.01)
        return None

    def close(self) -> None:
        self.session.close()
