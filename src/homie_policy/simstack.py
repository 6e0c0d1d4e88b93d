"""A simulated task scene's processes, started and stopped together: what collection and
evaluation run against.

`homie-policy collect` and `homie-policy eval` both need the same real stack on one local
Zenoh endpoint: `homie-robot --sim --scene TASK`, the head camera through `homie-video
--source sim`, sometimes `homie-record`, and one driving process per episode (the expert's
cockpit, or the policy). `SimStack` starts them with their logs in one folder, watches the
task verdict the simulator publishes with its sim state, and on the way out interrupts
every process (the recorder writes the episode it holds) and kills what does not stop.
A SIGTERM to the collector or evaluator takes the same way out, and on Linux its
processes get a SIGTERM of their own if it dies without one (a `kill -9`).
"""

from __future__ import annotations

import ctypes
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from homie_common.keys import RobotKeys
from homie_common.session import ZenohOptions, open_session
from homie_common.state import SimTask, unpack_sim_task

BIN = Path(sys.executable).parent
ROBOT = "g1a"
STOP_S = 20.0  # how long the stack's processes together get to stop once interrupted; then they are killed


def _die_with_parent() -> None:
    """In the child, before it runs: a SIGTERM once the process that started it ends (Linux prctl)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # not Linux: the stack's close() is then the only way out


def _terminate(signum, frame) -> None:
    raise SystemExit(128 + signum)


def exe(name: str) -> str:
    """A homie console script installed beside this Python."""
    path = BIN / name
    if not path.exists():
        raise FileNotFoundError(f"{name} is not installed beside {sys.executable}: pip install 'homie[all]'")
    return str(path)


class Verdicts:
    """The newest task status the robot published, with when each episode began and first succeeded."""

    def __init__(self, session, robot: str) -> None:
        self._lock = threading.Lock()
        self.latest: SimTask | None = None
        self.began: dict[int, float] = {}  # episode counter -> monotonic time first seen
        self.succeeded: dict[int, float] = {}  # episode counter -> monotonic time success first seen
        self._sub = session.declare_subscriber(RobotKeys(robot).sim_state, self._on)

    def _on(self, sample) -> None:
        try:
            task = unpack_sim_task(sample.payload.to_bytes())
        except ValueError:
            return
        if task is None:
            return
        now = time.monotonic()
        with self._lock:
            self.latest = task
            self.began.setdefault(task.episode, now)
            if task.success:
                self.succeeded.setdefault(task.episode, now)

    def of(self, seed: int) -> SimTask | None:
        """The newest status if it is of an episode laid out for `seed`."""
        with self._lock:
            t = self.latest
        return t if t is not None and t.seed == seed else None

    def close(self) -> None:
        self._sub.undeclare()


class SimStack:
    def __init__(self, task: str, logs: Path, port: int, seed: int = 0, size: str = "320x240") -> None:
        self.task, self.logs, self.seed, self.size = task, logs, seed, size
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self.procs: list[subprocess.Popen] = []
        self.session = None
        self.verdicts: Verdicts | None = None
        self._previous_term = None  # the SIGTERM handler to restore on the way out
        logs.mkdir(parents=True, exist_ok=True)

    def spawn(self, name: str, cmd: list[str]) -> subprocess.Popen:
        with open(self.logs / f"{name}.log", "ab") as log:
            p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                 preexec_fn=_die_with_parent)
        self.procs.append(p)
        return p

    def start(self, extra: dict[str, list[str]] | None = None, timeout_s: float = 60.0) -> None:
        """Robot and camera (and `extra` named processes), then wait for the scene's first verdict."""
        self.spawn("robot", [exe("homie-robot"), "--sim", "--scene", self.task, "--seed", str(self.seed),
                             "--listen", self.endpoint])
        self.spawn("video", [exe("homie-video"), "--robot", ROBOT, "--source", "sim", "--size", self.size,
                             "--fps", "15", "--connect", self.endpoint])
        for name, cmd in (extra or {}).items():
            self.spawn(name, cmd)
        self.session = open_session(ZenohOptions(connect=[self.endpoint]))
        self.verdicts = Verdicts(self.session, ROBOT)
        deadline = time.monotonic() + timeout_s
        while self.verdicts.latest is None:
            if time.monotonic() > deadline or any(p.poll() is not None for p in self.procs):
                raise RuntimeError(f"the robot, camera or recorder did not come up (logs in {self.logs})")
            time.sleep(0.1)

    def finish(self, p: subprocess.Popen, timeout_s: float) -> int | None:
        """Wait for one driving process; interrupt it after `timeout_s` (None: it had to be killed)."""
        try:
            rc = p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            p.send_signal(signal.SIGINT)
            try:
                rc = p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
                rc = None
        self.procs.remove(p)
        return rc

    def close(self) -> None:
        if self.verdicts is not None:
            self.verdicts.close()
        if self.session is not None:
            self.session.close()
        for p in reversed(self.procs):  # the recorder gets SIGINT first: it writes the episode it holds
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + STOP_S  # one deadline for all: they stop side by side, not in turn
        for p in self.procs:
            try:
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self.procs.clear()

    def __enter__(self) -> SimStack:
        if threading.current_thread() is threading.main_thread():
            self._previous_term = signal.signal(signal.SIGTERM, _terminate)
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.close()
        finally:
            if self._previous_term is not None:
                signal.signal(signal.SIGTERM, self._previous_term)
