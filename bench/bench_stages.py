"""What the always-on stage timestamps cost: the cockpit's per-packet record and per-state join.

    python bench/bench_stages.py [--n 100000] [--json bench/results/stages.json]

`sent` runs once per packet in the sender loop, `on_state` once per robot state (50 Hz)
on Zenoh's thread, `summary` whenever the page refreshes (10 Hz). Best and median of
several repeats, in µs per call.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe, machine_info  # noqa: E402

from homie_drive.stages import CommandStages  # noqa: E402
from homie_common.state import CommandEcho, RobotState  # noqa: E402

MS = 1_000_000


def timed(fn, n: int, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t = time.perf_counter_ns()
        for i in range(n):
            fn(i)
        out.append((time.perf_counter_ns() - t) / n / 1000)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    stages = CommandStages(source_id=1)
    base = time.time_ns()
    states = []
    for seq in range(4096):
        t = base + seq * MS
        stages.sent(seq, t, t + 10_000, t + 20_000)
        cmd = CommandEcho(seq, 1, t + 20_000, t + 200_000, t + 250_000, t + 5 * MS)
        states.append((RobotState(robot="g1a", t_ns=t + 6 * MS, mode="teleop", cmd=cmd), t + 6 * MS + 200_000))

    def record(i: int) -> None:
        stages.sent(i, base, base, base)

    def join(i: int) -> None:
        state, arrive = states[i % 4096]
        stages.on_state(state, arrive)

    results = {
        "sent_us": timed(record, a.n, a.repeats),
        "on_state_us": timed(lambda i: (stages.sent(i % 4096, base, base, states[i % 4096][0].cmd.t_send_ns), join(i)),
                             a.n // 10, a.repeats),
        "summary_us": timed(lambda i: stages.summary(), 2000, a.repeats),
    }
    info = machine_info()
    print(f"Machine: {describe(info)}")
    for name, v in results.items():
        print(f"{name:12s} best {min(v):7.2f} µs  median {statistics.median(v):7.2f} µs")
    if a.json:
        a.json.write_text(json.dumps({"machine": info, **{k: {"best": min(v), "median": statistics.median(v)}
                                                          for k, v in results.items()}}, indent=2))


if __name__ == "__main__":
    main()
