"""π_loco cost per control tick, and the 50 Hz control loop's timing jitter.

    python bench/bench_loco_tick.py --policy CKPT [--ticks 3000] [--json bench/results/loco_tick.json]

1. Observation building + inference per tick (LocoRunner.step on live MuJoCo readings),
   p50 / p99 / max, in µs (target p99 <= 1 ms).
2. The full control tick (policy + targets + 10 physics steps) run by a RateLoop at
   50 Hz for `--duration`: how late each tick starts against its schedule (p50 / p99 /
   max) and the overruns counted.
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
from homie_common.rate import RateLoop  # noqa: E402
from homie_robot.backends.mujoco_sim import MujocoBackend  # noqa: E402
from homie_robot.loco.runner import LocoRunner  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--policy", required=True)
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    g1 = load_profile("g1")
    runner = LocoRunner.from_checkpoint(a.policy, g1)
    backend = MujocoBackend(g1, harness=False)
    cmd = np.array([0.4, 0.0, 0.0, 0.74])
    q, kp, kd = g1.default_pose.copy(), g1.kp.copy(), g1.kd.copy()

    def tick(r):
        legs = runner.step(r, cmd)
        q[legs.idx], kp[legs.idx], kd[legs.idx] = legs.q, legs.kp, legs.kd
        backend.set_targets(q, kp, kd)
        backend.step(0.02)
        return backend.read()

    r = backend.read()
    step_us = []
    for _ in range(a.ticks):
        t = time.perf_counter_ns()
        runner.step(r, cmd)
        step_us.append((time.perf_counter_ns() - t) / 1e3)
        r = tick(r)  # advance the robot so readings stay realistic
    backend.reset()
    runner.reset()
    r = backend.read()
    loop = RateLoop(50.0)
    late_us = []
    end = time.monotonic() + a.duration
    while time.monotonic() < end and loop.wait():
        late_us.append(loop.late_ns / 1e3)
        r = tick(r)
    s, j = np.array(step_us), np.array(late_us)
    info = machine_info()
    res = {
        "machine": info,
        "policy_step_us": {"p50": float(np.percentile(s, 50)), "p99": float(np.percentile(s, 99)), "max": float(s.max())},
        "tick_start_late_us": {"p50": float(np.percentile(j, 50)), "p99": float(np.percentile(j, 99)), "max": float(j.max())},
        "overruns": loop.stats.overruns,
        "ticks_timed": len(j),
    }
    print(f"machine: {describe(info)}")
    print(f"obs + inference per tick: p50 {res['policy_step_us']['p50']:.0f} µs, p99 {res['policy_step_us']['p99']:.0f} µs, "
          f"max {res['policy_step_us']['max']:.0f} µs (target p99 <= 1000)")
    print(f"50 Hz loop, tick start lateness: p50 {res['tick_start_late_us']['p50']:.0f} µs, "
          f"p99 {res['tick_start_late_us']['p99']:.0f} µs, max {res['tick_start_late_us']['max']:.0f} µs, "
          f"{res['overruns']} overruns in {len(j)} ticks")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
