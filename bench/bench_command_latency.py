"""Cockpit-to-robot command latency on loopback, with the real processes.

    python bench/bench_command_latency.py [--duration 20] [--rates 250 1000] \
        [--json bench/results/command_latency.json] [--plot bench/results/command_latency.png]

Starts `homie-robot --sim` and, per rate, `homie-cockpit --input script` sending at that
rate. Latency is t_recv - t_send of every accepted packet, both stamped with the same
wall clock (one machine); the robot publishes the raw samples once a second in its state
and this script pools them over the run (p50, p99, p99.9, max), and also reports the
worst one-second p99. Delivery is packets accepted by the robot over packets sent.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe, machine_info  # noqa: E402

from homie_common.keys import RobotKeys  # noqa: E402
from homie_common.session import ZenohOptions, open_session  # noqa: E402
from homie_common.state import RobotState  # noqa: E402

BIN = Path(sys.executable).parent


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class States:
    def __init__(self, port: int) -> None:
        self.session = open_session(ZenohOptions(connect=[f"tcp/127.0.0.1:{port}"]))
        self.items: list[RobotState] = []
        self.lock = threading.Lock()
        self.sub = self.session.declare_subscriber(RobotKeys("g1a").state, self._on)

    def _on(self, sample) -> None:
        s = RobotState.from_bytes(sample.payload.to_bytes())
        with self.lock:
            self.items.append(s)

    def between(self, t0: int, t1: int) -> list[RobotState]:
        with self.lock:
            return [s for s in self.items if t0 <= s.t_ns <= t1]

    def last(self) -> RobotState | None:
        with self.lock:
            return self.items[-1] if self.items else None


def moving_script(seconds: float) -> str:
    lines = ["0 height=0.74 left_arm=0,0,0,0,0,0,0 right_arm=0,0,0,0,0,0,0 left_hand=open right_hand=open"]
    t = 1.0
    while t < seconds:
        a = 0.4 if int(t) % 2 else -0.4
        lines.append(f"{t:g} left_arm={a},0.2,0,0.6,0,0,0 right_arm={a},-0.2,0,0.6,0,0,0")
        t += 1.0
    lines.append(f"{seconds:g}")
    return "\n".join(lines) + "\n"


def run_rate(port: int, states: States, rate: float, seconds: float, workdir: Path) -> dict:
    script = workdir / f"bench_{rate:g}.txt"
    script.write_text(moving_script(seconds))
    stats_file = workdir / f"stats_{rate:g}.json"
    before = states.last().counters["accepted"]
    subprocess.run(
        [str(BIN / "homie-cockpit"), "--connect", f"tcp/127.0.0.1:{port}", "--input", "script", str(script),
         "--rate", str(rate), "--json", str(stats_file)],
        check=True, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    time.sleep(1.2)  # let the last per-second window and the final counters arrive
    sent = json.loads(stats_file.read_text())
    run_states = states.between(sent["first_send_ns"], sent["last_send_ns"] + int(1.1e9))
    chunks = [s.latency_samples_us for s in run_states if s.latency_samples_us is not None]
    lat = np.concatenate(chunks).astype(float)  # µs
    w_p99 = np.array([np.percentile(c, 99) for c in chunks if c.size > rate * 0.5])
    accepted = states.last().counters["accepted"] - before
    return {
        "rate_hz": rate,
        "sent": sent["sent"],
        "accepted": accepted,
        "delivery": accepted / sent["sent"],
        "send_rate_hz": sent["sent"] / sent["duration_s"],
        "sender_overruns": sent["overruns"],
        "packets_timed": int(lat.size),
        "latency_us": {k: float(np.percentile(lat, q)) for k, q in (("p50", 50), ("p99", 99), ("p99.9", 99.9), ("max", 100))},
        "worst_second_p99_us": float(w_p99.max()),
        "_samples_us": lat.tolist(),
    }


def plot(results: list[dict], path: Path, machine: str) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plot (pip install -e '.[bench]')")
        return
    fig, ax = plt.subplots(figsize=(7, 4))
    bins = np.logspace(1, 4, 80)
    for r in results:
        ax.hist(r["_samples_us"], bins=bins, histtype="step", linewidth=1.5,
                label=f"{r['rate_hz']:g} Hz: p50 {r['latency_us']['p50']:.0f} µs, p99 {r['latency_us']['p99']:.0f} µs")
    ax.set_xscale("log")
    ax.axvline(1000, color="grey", linestyle="--", linewidth=1)
    ax.text(1030, ax.get_ylim()[1] * 0.9, "1 ms target", color="grey")
    ax.set_xlabel("command latency t_recv - t_send (µs)")
    ax.set_ylabel("packets")
    ax.set_yscale("log")
    ax.set_title("cockpit -> robot on loopback", fontsize=10)
    fig.text(0.01, 0.01, machine, fontsize=7, color="grey")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"plot: {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--rates", type=float, nargs="+", default=[250.0, 1000.0])
    ap.add_argument("--json", type=Path)
    ap.add_argument("--plot", type=Path)
    a = ap.parse_args()
    port = free_port()
    robot = subprocess.Popen(
        [str(BIN / "homie-robot"), "--sim", "--listen", f"tcp/127.0.0.1:{port}"],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    states = States(port)
    results = []
    try:
        end = time.monotonic() + 30
        while states.last() is None and time.monotonic() < end:
            time.sleep(0.05)
        if states.last() is None:
            raise SystemExit("robot published no state within 30 s")
        with tempfile.TemporaryDirectory() as d:
            for rate in a.rates:
                print(f"running {rate:g} Hz for {a.duration:g} s ...", flush=True)
                results.append(run_rate(port, states, rate, a.duration, Path(d)))
    finally:
        states.session.close()
        robot.terminate()
        robot.wait(timeout=10)
    info = machine_info()
    print(f"\nmachine: {describe(info)}")
    print("| rate | sent | delivered | p50 | p99 | p99.9 | max | worst 1 s p99 |")
    print("|---|---|---|---|---|---|---|---|")
    for r in results:
        q = r["latency_us"]
        print(
            f"| {r['rate_hz']:g} Hz | {r['sent']} | {100 * r['delivery']:.3f} % | {q['p50']:.0f} µs | {q['p99']:.0f} µs "
            f"| {q['p99.9']:.0f} µs | {q['max']:.0f} µs | {r['worst_second_p99_us']:.0f} µs |"
        )
    if a.plot:
        a.plot.parent.mkdir(parents=True, exist_ok=True)
        plot(results, a.plot, describe(info))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        clean = [{k: v for k, v in r.items() if not k.startswith("_")} for r in results]
        a.json.write_text(json.dumps({"machine": info, "seconds": a.duration, "results": clean}, indent=2))


if __name__ == "__main__":
    main()
