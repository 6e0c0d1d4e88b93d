"""SIGTERM to exit, for every long-running homie program, with one CPU-bound process per core beside it.

    python bench/bench_sigterm.py [--repeat 3] [--no-load] [--json bench/results/sigterm.json]

Each program is started the way a user starts it, given time to be fully up (the robot
publishing state, the others connected and working), then sent SIGTERM; the figure is
the wall time until its process is gone. Every program must be gone within 2 s.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import describe, machine_info  # noqa: E402
from tests.conftest import free_port  # noqa: E402
from tests.e2e.procs import StateRecorder, console_script  # noqa: E402


def start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
                            start_new_session=True)


def stop_time(p: subprocess.Popen) -> float:
    t = time.monotonic()
    p.send_signal(signal.SIGTERM)
    try:
        p.wait(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
        return float("inf")
    return time.monotonic() - t


def one_round(tmp: Path) -> dict[str, float]:
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    robot = start([console_script("homie-robot"), "--sim", "--listen", ep])
    rec = StateRecorder(port)
    out: dict[str, float] = {}
    try:
        t0 = time.monotonic()
        while rec.latest() is None and time.monotonic() - t0 < 300:
            time.sleep(0.2)
        others = {
            "homie-video": start([console_script("homie-video"), "--source", "sim", "--connect", ep]),
            "homie-record": start([console_script("homie-record"), "--connect", ep, "--out", str(tmp / "rec"),
                                   "--task", "bench"]),
            # every device emulated on ptys: it drives until it is told to stop
            "homie-cockpit": start([console_script("homie-cockpit"), "--emulate", "--connect", ep,
                                    "--rt-priority", "0", "--lease-wait", "120"]),
        }
        time.sleep(15.0)  # everyone up: the video rendering, the recorder recording, the cockpit driving
        for name, p in others.items():
            if p.poll() is not None:
                raise RuntimeError(f"{name} had exited (status {p.returncode}) before the SIGTERM")
            out[name] = stop_time(p)
        out["homie-robot"] = stop_time(robot)
    finally:
        rec.close()
        if robot.poll() is None:
            os.killpg(robot.pid, signal.SIGKILL)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-load", action="store_true", help="without the CPU-bound processes")
    ap.add_argument("--json", type=Path, metavar="FILE")
    args = ap.parse_args()
    tmp = Path("/tmp/bench_sigterm")
    tmp.mkdir(exist_ok=True)
    load = [] if args.no_load else [start([sys.executable, "-c", "while True: pass"]) for _ in range(os.cpu_count() or 2)]
    rounds = []
    try:
        for i in range(args.repeat):
            rounds.append(one_round(tmp))
            print(f"round {i + 1}: " + ", ".join(f"{k} {v:.2f} s" for k, v in rounds[-1].items()), flush=True)
    finally:
        for p in load:
            p.kill()
    worst = {k: max(r[k] for r in rounds) for k in rounds[0]}
    print("worst: " + ", ".join(f"{k} {v:.2f} s" for k, v in worst.items()) + f"; {describe(machine_info())}, "
          f"{'no load' if args.no_load else f'{len(load)} CPU-bound processes beside'}")
    if args.json:
        args.json.write_text(json.dumps({"machine": machine_info(), "load_processes": len(load), "rounds": rounds,
                                         "worst_s": worst}, indent=2))
    return 0 if all(v <= 2.0 for v in worst.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
