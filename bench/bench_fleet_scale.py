"""A fleet through one router: N robots, each driven by its own cockpit at 250 Hz, and a viewer.

    python bench/bench_fleet_scale.py [--robots 1 4 8 16] [--seconds 20] [--json F] [--plot F.png]

For each N: `homie-router`, N `homie-robot --backend kinematic` (the robot service whole:
intake, lease, supervisor, 50 Hz control, state; no physics, so that the figure is the
network's and not MuJoCo's), N `homie-cockpit` playing a script at 250 Hz, every process a
Zenoh client of the router (`--zenoh-mode client`), and this process as the viewer,
subscribed to every robot's state. Per robot: the command's sent -> received p50/p99 (the
cockpit's echo-based figure), delivery (packets the robot accepted over packets its cockpit
sent) and the state rate the viewer got; and the CPU each kind of process used.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.machine import describe, machine_info  # noqa: E402
from homie_common.session import ZenohOptions, open_session  # noqa: E402
from homie_common.state import RobotState  # noqa: E402
from tests.conftest import free_port  # noqa: E402
from tests.e2e.procs import console_script  # noqa: E402

TICK_S = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / TICK_S


def spawn(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(args, stdout=open(log, "w"), stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            start_new_session=True)


def stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()


class Viewer:
    """Every robot's state through the router: a count per robot and the newest of each."""

    def __init__(self, endpoint: str) -> None:
        self.session = open_session(ZenohOptions(connect=[endpoint], mode="client"))
        self.count: Counter[str] = Counter()
        self.latest: dict[str, RobotState] = {}
        self._lock = threading.Lock()
        self._sub = self.session.declare_subscriber("homie/*/state", self._on)

    def _on(self, sample) -> None:
        robot = str(sample.key_expr).split("/")[1]
        s = RobotState.from_bytes(sample.payload.to_bytes())
        with self._lock:
            self.count[robot] += 1
            self.latest[robot] = s

    def close(self) -> None:
        self.session.close()


def one(n: int, seconds: float, rate: float) -> dict:
    tmp, port = Path(tempfile.mkdtemp()), free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    client = ["--connect", endpoint, "--zenoh-mode", "client"]
    router = spawn([console_script("homie-router"), "--listen", endpoint], tmp / "router.log")
    time.sleep(1.5)
    ids = [f"r{i:02d}" for i in range(n)]
    robots = [spawn([console_script("homie-robot"), "--backend", "kinematic", "--robot", r, *client], tmp / f"{r}.log")
              for r in ids]
    viewer = Viewer(endpoint)
    cockpits: list[subprocess.Popen] = []
    try:
        deadline = time.monotonic() + 60 + 5 * n
        while len(viewer.latest) < n:
            if time.monotonic() > deadline:
                raise RuntimeError(f"only {len(viewer.latest)} of {n} robots came up")
            time.sleep(0.2)
        script = tmp / "hold.txt"
        script.write_text(f"0 vx=0 height=0.74\n{seconds}\n")
        cockpits = [spawn([console_script("homie-cockpit"), "--robot", r, *client, "--rate", str(rate), "--input", "script",
                           str(script), "--json", str(tmp / f"{r}.json")], tmp / f"cockpit-{r}.log") for r in ids]
        time.sleep(3.0)  # lease and engage
        with viewer._lock:
            counts0 = dict(viewer.count)
        cpu0 = {"router": cpu_s(router.pid), "robots": sum(cpu_s(p.pid) for p in robots),
                "cockpits": sum(cpu_s(p.pid) for p in cockpits)}
        t0, children0 = time.monotonic(), resource.getrusage(resource.RUSAGE_CHILDREN)
        for c in cockpits:
            c.wait(timeout=seconds + 120)
        dt = time.monotonic() - t0
        children = resource.getrusage(resource.RUSAGE_CHILDREN)  # the cockpits, reaped: their whole run
        cpu = {"router": cpu_s(router.pid) - cpu0["router"], "robots": sum(cpu_s(p.pid) for p in robots) - cpu0["robots"],
               "cockpits": children.ru_utime + children.ru_stime - children0.ru_utime - children0.ru_stime - cpu0["cockpits"]}
        time.sleep(1.0)  # the last states
        with viewer._lock:
            counts = {r: viewer.count[r] - counts0.get(r, 0) for r in ids}
            final = dict(viewer.latest)
    finally:
        viewer.close()
        stop(cockpits + robots + [router])
    per = {}
    for r in ids:
        rep = json.loads((tmp / f"{r}.json").read_text())
        stage = rep["command_path"]["stages_ms"].get("sent_to_received", {})
        per[r] = {"sent": rep["sent"], "accepted": final[r].counters.get("accepted", 0),
                  "sent_to_received_ms": stage, "state_hz": counts[r] / dt}
    p99 = [v["sent_to_received_ms"].get("p99", float("nan")) for v in per.values()]
    p50 = [v["sent_to_received_ms"].get("p50", float("nan")) for v in per.values()]
    delivery = [v["accepted"] / max(v["sent"], 1) for v in per.values()]
    return {"robots": n, "per_robot": per, "command_p99_ms_worst": round(float(np.nanmax(p99)), 3),
            "command_p99_ms_median": round(float(np.nanmedian(p99)), 3),
            "command_p50_ms_median": round(float(np.nanmedian(p50)), 3),
            "delivery_worst": round(float(min(delivery)), 5), "state_hz_min": round(min(counts.values()) / dt, 1),
            "cpu_core_fraction": {k: round(v / dt, 3) for k, v in cpu.items()}}


def plot(results: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ns = [r["robots"] for r in results]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    a.plot(ns, [r["command_p99_ms_worst"] for r in results], "o-", label="p99, worst robot")
    a.plot(ns, [r["command_p99_ms_median"] for r in results], "s-", label="p99, median robot")
    a.plot(ns, [r["command_p50_ms_median"] for r in results], "^-", label="p50, median robot")
    a.axhline(2 * results[0]["command_p99_ms_worst"], color="grey", ls="--", label="2x the N=1 p99")
    a.set_yscale("log")
    a.set_xlabel("robots (one cockpit each, 250 Hz)")
    a.set_ylabel("command sent -> received (ms)")
    a.legend()
    b.plot(ns, [100 * r["delivery_worst"] for r in results], "o-")
    b.axhline(99.9, color="grey", ls="--")
    b.set_xlabel("robots")
    b.set_ylabel("delivery, worst robot (%)")
    fig.suptitle("A fleet through one homie-router")
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", type=int, nargs="+", default=[1, 4, 8, 16])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate", type=float, default=250.0)
    ap.add_argument("--json")
    ap.add_argument("--plot")
    args = ap.parse_args()
    info = machine_info()
    print(describe(info))
    results = []
    for n in args.robots:
        r = one(n, args.seconds, args.rate)
        results.append(r)
        print(f"N={n:2d}: command sent->received p50 {r['command_p50_ms_median']} ms (median robot), p99 "
              f"{r['command_p99_ms_median']} ms (median) / {r['command_p99_ms_worst']} ms (worst); delivery worst "
              f"{100 * r['delivery_worst']:.3f} %; state >= {r['state_hz_min']} Hz per robot; CPU router "
              f"{r['cpu_core_fraction']['router']}, robots {r['cpu_core_fraction']['robots']}, cockpits "
              f"{r['cpu_core_fraction']['cockpits']} cores", flush=True)
    out = {"machine": info, "rate_hz": args.rate, "seconds": args.seconds, "results": results}
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    if args.plot:
        plot(results, Path(args.plot))


if __name__ == "__main__":
    main()
