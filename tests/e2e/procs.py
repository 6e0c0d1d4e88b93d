"""Real homie processes for end-to-end tests, and a state recorder on its own Zenoh session."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import zenoh

from homie_common.keys import RobotKeys
from homie_common.session import ZenohOptions, open_session
from homie_common.state import RobotState

BIN = Path(sys.executable).parent


def console_script(name: str) -> str:
    path = BIN / name
    if not path.exists():
        raise RuntimeError(f"{name} is not installed in {BIN}: pip install -e .")
    return str(path)


class Proc:
    """A subprocess whose output goes to a log file the test can show on failure."""

    def __init__(self, args: list[str], log: Path) -> None:
        self.args = args
        self.log_path = log
        self._log = open(log, "wb")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.p = subprocess.Popen(args, stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)

    def output(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def terminate_and_time(self, sig: int = signal.SIGTERM, timeout: float = 10.0) -> float:
        """Send `sig`, return seconds until exit (raises if it does not exit in `timeout`)."""
        t = time.monotonic()
        self.p.send_signal(sig)
        self.p.wait(timeout=timeout)
        return time.monotonic() - t

    def wait(self, timeout: float) -> int:
        return self.p.wait(timeout=timeout)

    def stop(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait()
        self._log.close()


def robot(port: int, log: Path, *extra: str, robot_id: str = "g1a") -> Proc:
    return Proc(
        [console_script("homie-robot"), "--sim", "--robot", robot_id, "--listen", f"tcp/127.0.0.1:{port}", *extra], log
    )


def cockpit(port: int, log: Path, *extra: str, robot_id: str = "g1a") -> Proc:
    return Proc(
        [console_script("homie-cockpit"), "--robot", robot_id, "--connect", f"tcp/127.0.0.1:{port}", *extra], log
    )


class StateRecorder:
    """Records every state message with its arrival time (wall clock, ns)."""

    def __init__(self, port: int, robot_id: str = "g1a", config_file: Path | None = None) -> None:
        opts = ZenohOptions(config_file=config_file) if config_file else ZenohOptions(connect=[f"tcp/127.0.0.1:{port}"])
        self.session = open_session(opts)
        self.states: list[tuple[int, RobotState]] = []
        self.joint_names: list[str] | None = None
        self._lock = threading.Lock()
        self._sub = self.session.declare_subscriber(RobotKeys(robot_id).state, self._on_state)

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

    def wait_ready(self, proc: "Proc", timeout: float = 30.0) -> RobotState:
        """The first state from `proc`'s robot; fails at once, with its output, if it exits."""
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
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            s = self.latest()
            if s is not None and cond(s):
                return s
            time.sleep(0.01)
        return None

    def close(self) -> None:
        self.session.close()
