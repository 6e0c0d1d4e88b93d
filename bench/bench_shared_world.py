"""Physics cost of one control period: a G1 alone vs the two-robot handover world.

    python bench/bench_shared_world.py [--periods 500] [--repeats 5] [--json bench/results/shared_world.json]

Each period is 0.02 s of simulated time (10 MuJoCo steps, harness on, arms reaching so
the hands meet in the shared world). Reports the per-period cost (p50, p99, best of the
repeats' medians) and the real-time factor, 20 ms over the median: above 1 the world keeps
up with the 50 Hz control loops with time to spare.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe, machine_info  # noqa: E402

from homie_common.profiles import load_profile  # noqa: E402
from homie_sim.scene import HANDOVER  # noqa: E402
from homie_robot.backends.mujoco_sim import MujocoBackend  # noqa: E402
from homie_robot.backends.shared_world import SharedWorld  # noqa: E402

PERIOD = 0.02


def reaching(g1) -> np.ndarray:
    q = g1.default_pose.copy()
    for side in ("left", "right"):
        q[g1.joint_names.index(f"{side}_shoulder_pitch_joint")] = -1.2
    return q


def time_periods(step, periods: int) -> np.ndarray:
    out = np.empty(periods)
    for i in range(periods):
        t = time.perf_counter_ns()
        step()
        out[i] = (time.perf_counter_ns() - t) / 1e3
    return out


def measure(name: str, make, periods: int, repeats: int) -> dict:
    medians, p99s = [], []
    for _ in range(repeats):
        step = make()
        us = time_periods(step, periods)
        medians.append(float(np.median(us)))
        p99s.append(float(np.percentile(us, 99)))
    best = int(np.argmin(medians))
    res = {"p50_us": medians[best], "p99_us": p99s[best], "realtime_factor": PERIOD * 1e6 / medians[best]}
    print(f"{name:28s} p50 {res['p50_us']:8.0f} µs  p99 {res['p99_us']:8.0f} µs  real-time x{res['realtime_factor']:.1f}")
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--periods", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    g1 = load_profile("g1")
    q = reaching(g1)

    def alone():
        b = MujocoBackend(g1, harness=True)

        def step():
            b.set_targets(q, g1.kp, g1.kd)
            b.step(PERIOD)
        return step

    def shared():
        w = SharedWorld(g1, HANDOVER, ["g1a", "g1b"])

        def step():
            for r in w.robots:
                w.set_targets(r, q, g1.kp, g1.kd)
            w.step_all(PERIOD)
        return step

    info = machine_info()
    print(f"machine: {describe(info)}; {a.periods} periods x {a.repeats} repeats, best median")
    results = {"one G1 alone": measure("one G1 alone", alone, a.periods, a.repeats),
               "handover world (two G1s)": measure("handover world (two G1s)", shared, a.periods, a.repeats)}
    ratio = results["handover world (two G1s)"]["p50_us"] / results["one G1 alone"]["p50_us"]
    print(f"shared world / alone: x{ratio:.2f} per period")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"machine": info, "periods": a.periods, "repeats": a.repeats,
                                      "results": results, "ratio": ratio}, indent=2))


if __name__ == "__main__":
    main()
