"""How fast the real processes react: the timing figures the end-to-end tests no longer assert.

    python bench/bench_e2e_timing.py [--repeat 3] [--json bench/results/e2e_timing.json]

The tests (tests/e2e, tests/video) check that each of these happens, and how; on a slow or
shared machine any fixed bound on *how fast* would fail for the wrong reason, so the
numbers are measured here, each `--repeat` times (median and worst printed):

- stop: SIGTERM / SIGINT to exit, for `homie-robot --sim`, `--scene handover`, the cockpit,
  `homie-video --source pattern` (watched, and unwatched on SIGINT) and homie-video retrying
  a missing camera (earlier test bound: 2 s each);
- the loop: a scripted cockpit's send rate (its default 250 Hz; the test wanted > 90 % of
  it), the robot's state rate (50 Hz), `homie-probe rates` on both;
- the watchdog: last packet sent to the first state in hold (test bound: 0.3 s);
- the lease: kill -9 of the holder to the lease event that frees it (test bound: 50 ms).
Everything on one machine, one wall clock.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import msgpack
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe, machine_info  # noqa: E402

from homie_common.keys import RobotKeys  # noqa: E402
from homie_common.session import ZenohOptions, open_session  # noqa: E402
from homie_common.state import RobotState  # noqa: E402

BIN = Path(sys.executable).parent
LONG = "0 vx=0 left_arm=0,0,0,0,0,0,0\n120\n"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Run:
    """Processes of one measurement, each in its own session, all gone when it ends."""

    def __init__(self, work: Path) -> None:
        self.work, self.procs = work, []

    def start(self, name: str, *args: str) -> subprocess.Popen:
        log = open(self.work / f"{name}.log", "wb")
        p = subprocess.Popen([str(BIN / args[0]), *args[1:]], stdout=log, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL, start_new_session=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
        self.procs.append(p)
        return p

    def __enter__(self) -> Run:
        return self

    def __exit__(self, *exc) -> None:
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


def stop_s(p: subprocess.Popen, sig: int = signal.SIGTERM) -> float:
    """Seconds from `sig` to exit (status 0 wanted, as the tests check)."""
    if p.poll() is not None:
        raise RuntimeError(f"{' '.join(p.args)} exited ({p.returncode}) before it was signalled")
    t = time.monotonic()
    p.send_signal(sig)
    p.wait(timeout=60)
    took = time.monotonic() - t
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(p.args)} exited with {p.returncode} on signal {sig}")
    return took


class Watch:
    """States and lease events of one robot, stamped on arrival."""

    def __init__(self, port: int, robot: str = "g1a") -> None:
        self.session = open_session(ZenohOptions(connect=[f"tcp/127.0.0.1:{port}"]))
        self.states: list[RobotState] = []
        self.events: list[dict] = []
        self.lock = threading.Lock()
        keys = RobotKeys(robot)
        self.session.declare_subscriber(keys.state, self._state)
        self.session.declare_subscriber(keys.lease_events, self._event)

    def _state(self, sample) -> None:
        with self.lock:
            self.states.append(RobotState.from_bytes(sample.payload.to_bytes()))

    def _event(self, sample) -> None:
        with self.lock:
            self.events.append(msgpack.unpackb(sample.payload.to_bytes()))

    def until(self, cond, timeout: float = 60.0):
        """The first state from now on that meets `cond`."""
        with self.lock:
            since = len(self.states)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.lock:
                hit = next((s for s in self.states[since:] if cond(s)), None)
            if hit is not None:
                return hit
            time.sleep(0.01)
        raise RuntimeError("timed out waiting for the robot")

    def close(self) -> None:
        self.session.close()


def wait_ready(port: int, robot: str = "g1a") -> None:
    """Until the robot on `port` publishes state: its signal handlers are in place by then."""
    w = Watch(port, robot)
    try:
        w.until(lambda s: True, timeout=120)
    finally:
        w.close()


def wait_log(path: Path, text: str, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while text not in path.read_text(errors="replace"):
        if time.monotonic() > end:
            raise RuntimeError(f"{text!r} never appeared in {path}")
        time.sleep(0.05)


def robot_round(work: Path) -> dict:
    """One robot: the loop's rates, the watchdog, the lease after kill -9, the stops."""
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    with Run(work) as run:
        t0 = time.monotonic()
        robot = run.start("robot", "homie-robot", "--sim", "--policy", "none", "--listen", ep)
        w = Watch(port)
        try:
            w.until(lambda s: True)
            out = {"robot_first_state_s": time.monotonic() - t0}
            script, stats = work / "s.txt", work / "c.json"
            script.write_text("0 vx=0 left_arm=0,0,0,0,0,0,0\n6\n")
            run.start("cockpit", "homie-cockpit", "--connect", ep, "--input", "script", str(script), "--json", str(stats)).wait(60)
            c = json.loads(stats.read_text())
            out["cockpit_sent_hz"] = (c["sent"] - 1) / ((c["last_send_ns"] - c["first_send_ns"]) / 1e9)
            w.until(lambda s: s.mode == "hold" and s.t_ns > c["last_send_ns"])
            with w.lock:
                hold = next(s for s in w.states if s.mode == "hold" and s.t_ns > c["last_send_ns"])
            out["last_packet_to_hold_ms"] = (hold.t_ns - c["last_send_ns"]) / 1e6
            (work / "long.txt").write_text(LONG)
            holder = run.start("holder", "homie-cockpit", "--connect", ep, "--input", "script", str(work / "long.txt"),
                               "--source-id", "11")
            w.until(lambda s: s.lease_holder == 11 and s.mode == "teleop")
            rates = work / "rates.json"
            subprocess.run([str(BIN / "homie-probe"), "rates", "--connect", ep, "--count", "500", "--duration", "30",
                            "--json", str(rates)], capture_output=True, timeout=90, check=True)
            r = json.loads(rates.read_text())
            out["probe_cmd_hz"] = next(iter(r["cmd"].values()))["rate_hz"]
            out["probe_state_hz"] = r["state"]["rate_hz"]
            with w.lock:
                n_events = len(w.events)
            t_kill = time.time_ns()
            holder.kill()
            w.until(lambda s: s.lease_holder is None)
            freed = None
            for _ in range(500):  # the event may come a moment after the state
                with w.lock:
                    freed = next((e for e in w.events[n_events:] if e["holder"] is None), None)
                if freed is not None:
                    break
                time.sleep(0.01)
            if freed is None:
                raise RuntimeError(f"no lease event freeing the holder: {w.events[n_events:]}")
            out["kill9_to_lease_free_ms"] = (freed["t_ns"] - t_kill) / 1e6
            second = run.start("second", "homie-cockpit", "--connect", ep, "--input", "script", str(work / "long.txt"),
                               "--source-id", "22")
            w.until(lambda s: s.mode == "teleop" and s.lease_holder == 22)
            out["cockpit_sigterm_s"] = stop_s(second)
        finally:
            w.close()
        out["robot_sigterm_s"] = stop_s(robot)
        port2 = free_port()
        robot2 = run.start("robot2", "homie-robot", "--sim", "--listen", f"tcp/127.0.0.1:{port2}")
        wait_ready(port2)
        out["robot_sigint_s"] = stop_s(robot2, signal.SIGINT)
        port3 = free_port()
        handover = run.start("handover", "homie-robot", "--sim", "--scene", "handover", "--listen", f"tcp/127.0.0.1:{port3}")
        wait_ready(port3, "g1b")
        out["handover_sigterm_s"] = stop_s(handover)
    return out


def video_round(work: Path) -> dict:
    from homie_common.video import VideoReceiver

    port = free_port()
    out = {}
    session = open_session(ZenohOptions(listen=[f"tcp/127.0.0.1:{port}"]))
    try:
        with Run(work) as run:
            rx = VideoReceiver(session, "g1a", "head")
            v = run.start("video", "homie-video", "--source", "pattern", "--connect", f"tcp/127.0.0.1:{port}")
            if rx.wait_frame(60.0) is None:
                raise RuntimeError("no video frame")
            out["video_watched_sigterm_s"] = stop_s(v)
            rx.close()
            v = run.start("video-unwatched", "homie-video", "--source", "pattern", "--connect", f"tcp/127.0.0.1:{port}",
                          "--robot", "g1z")
            wait_log(work / "video-unwatched.log", "publishing pattern")
            out["video_unwatched_sigint_s"] = stop_s(v, signal.SIGINT)
            v = run.start("video-missing", "homie-video", "--source", "v4l2:/dev/video-homie-missing", "--retry", "0.2",
                          "--connect", f"tcp/127.0.0.1:{port}")
            wait_log(work / "video-missing.log", "no such device")
            out["video_retrying_sigterm_s"] = stop_s(v)
    finally:
        session.close()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    info = machine_info()
    print(f"machine: {describe(info)}")
    runs: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="bench-e2e-") as tmp:
        for i in range(a.repeat):
            work = Path(tmp) / f"run{i}"
            work.mkdir()
            runs.append({**robot_round(work), **video_round(work)})
            print(f"round {i + 1}/{a.repeat} done", flush=True)
    print(f"{'figure':<28} {'median':>10} {'worst':>10}")
    summary = {}
    for key in runs[0]:
        values = np.array([r[key] for r in runs])
        worst = values.min() if key.endswith("_hz") else values.max()
        summary[key] = {"median": float(np.median(values)), "worst": float(worst)}
        print(f"{key:<28} {np.median(values):>10.3f} {worst:>10.3f}")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"machine": info, "runs": runs, "summary": summary}, indent=2) + "\n")
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
