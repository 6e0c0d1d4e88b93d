"""Chaos soak: a driven robot under random faults, with its safety invariants checked all along.

    python bench/bench_chaos.py [--minutes 10] [--seed 0] [--json bench/results/chaos.json] [--plot FILE]

A `homie-robot --sim` (the shipped π_loco, no harness) is driven by a `homie-cockpit`
playing the wave script over and over, a `homie-video --source sim` films it, and every few
seconds one fault is injected at random:

- `cut`: the cockpit is frozen (SIGSTOP) for 0.3-2.5 s, which is what a cut link looks like
  from the robot, then thawed;
- `kill`: the cockpit is killed (SIGKILL) and a new one started;
- `flood`: 2 s of malformed packets at 4 000/s from another session;
- `lease`: a storm of 200 lease requests (acquire, release, transfer, engage, reset, with
  ids, secrets and names that are not the holder's);
- `spoof`: packets in the holder's name: plain v1 ones and v2 ones with a guessed secret,
  e-stops among them;
- `video`: the video service is killed and restarted.

Invariants, from every state message the robot publishes (50 Hz) and from its counters:
no packet from anyone but the cockpit is accepted (no state echoes a forged packet as the
last accepted one, and each spoof and flood burst is counted as rejected, to the packet:
they are sent reliably), no upper-body target moves faster than the
slew limit between two ticks, the robot never falls, is never damped or e-stopped, the
robot process never exits; and its memory (RSS) over the run. Also reported: faults by kind,
the control loop's rate per 10 s window. No fault is aimed to make the robot fall: a fall
would be a violation.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from homie_common import qos  # noqa: E402
from homie_common.keys import RobotKeys  # noqa: E402
from homie_common.lease import LeaseRequest  # noqa: E402
from homie_common.packet import ALL_VALID, CommandPacket, Flag, encode  # noqa: E402
from homie_common.profiles import load_profile  # noqa: E402
from homie_common.session import ZenohOptions, open_session  # noqa: E402

from bench.machine import describe, machine_info  # noqa: E402
from tests.conftest import free_port  # noqa: E402
from tests.e2e.procs import Proc, StateRecorder, cockpit, console_script, robot  # noqa: E402

COCKPIT_ID = 61
MAX_VEL = 3.0  # rad/s, the robot's default upper-body slew limit (homie-robot --max-vel)
TICK_S = 0.02
BAD_MODES = ("fallen", "damping", "estop")
SPOOF_T_SEND = 1_000_000_000  # the send stamps of forged packets (1970): an echo of one means it was accepted


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


class Checker:
    """Watches every state for the invariants; keeps the violations with their time."""

    def __init__(self, g1) -> None:
        self.arms = g1.arm_idx
        self.prev = None
        self.violations: list[dict] = []
        self.states = 0
        self.modes: Counter = Counter()
        self.max_step = 0.0
        self.t0 = time.monotonic()

    def see(self, s) -> None:
        self.states += 1
        self.modes[s.mode] += 1
        t = time.monotonic() - self.t0
        if s.mode in BAD_MODES:
            self.violate(t, "mode", f"{s.mode}: {s.reason}")
        if s.cmd is not None and SPOOF_T_SEND <= s.cmd.t_send_ns < SPOOF_T_SEND + 10_000:
            self.violate(t, "accepted", f"a forged packet was accepted (seq {s.cmd.seq})")
        if self.prev is not None and s.q_target.size and self.prev.q_target.size:
            ticks = max(1, s.loop["ticks"] - self.prev.loop["ticks"])
            step = float(np.abs(s.q_target[self.arms] - self.prev.q_target[self.arms]).max()) / ticks
            self.max_step = max(self.max_step, step)
            if step > MAX_VEL * TICK_S * 1.01 + 1e-5:
                self.violate(t, "slew", f"an arm target moved {step:.3f} rad in one tick (limit {MAX_VEL * TICK_S:.3f})")
        self.prev = s

    def violate(self, t: float, kind: str, what: str) -> None:
        if len(self.violations) < 200:
            self.violations.append({"t_s": round(t, 2), "kind": kind, "what": what})


def spoof_packets(state, rng: random.Random, n: int) -> list[bytes]:
    out = []
    for k in range(n):
        flags = int(ALL_VALID | (Flag.ESTOP if rng.random() < 0.3 else 0))
        p = CommandPacket(flags, state.lease_holder or COCKPIT_ID, state.lease_epoch,
                          (state.cmd.seq if state.cmd else 0) + rng.randrange(1, 2**31), SPOOF_T_SEND + k,
                          (0.0, 0.0, 0.0, 0.74), (0.0, 0.0, 0.0, 1.2, 0.0, 0.0, 0.0) * 2)
        out.append(encode(p, None if k % 2 else rng.randbytes(16)))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, metavar="FILE")
    ap.add_argument("--plot", type=Path, metavar="FILE")
    ap.add_argument("--logs", type=Path, default=Path("/tmp/bench_chaos"))
    args = ap.parse_args()
    rng = random.Random(args.seed)
    g1 = load_profile("g1")
    args.logs.mkdir(parents=True, exist_ok=True)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    rob = robot(port, args.logs / "robot.log")
    rec = StateRecorder(port)
    attacker = open_session(ZenohOptions(connect=[endpoint]))
    keys = RobotKeys("g1a")
    checker = Checker(g1)
    faults: Counter = Counter()
    expected_rejects = 0
    procs: dict[str, Proc] = {}
    runs = Counter()

    def start(name: str) -> None:
        runs[name] += 1
        log = args.logs / f"{name}{runs[name]}.log"
        if name == "cockpit":
            procs[name] = cockpit(port, log, "--input", "script", "wave", "--source-id", str(COCKPIT_ID),
                                  "--rt-priority", "0", "--lease-wait", "10")
        else:
            procs[name] = Proc([console_script("homie-video"), "--source", "sim", "--connect", endpoint, "--fps", "10"], log)

    seen = [0]

    def watch() -> None:
        while not stop.is_set():
            states = rec.snapshot()
            for s in states[seen[0]:]:
                checker.see(s)
            seen[0] = len(states)
            time.sleep(0.2)

    stop = threading.Event()
    window_rates: list[float] = []
    memory: list[tuple[float, float]] = []
    try:
        rec.wait_ready(rob, timeout=300)
        start("cockpit")
        start("video")
        if rec.wait_for(lambda s: s.lease_holder == COCKPIT_ID and s.mode == "teleop", timeout=60) is None:
            raise SystemExit(f"the cockpit never drove: {procs['cockpit'].output()[-2000:]}")
        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        flood_pub = qos.QoS(qos.COMMAND.priority, zenoh.CongestionControl.BLOCK, True).publisher(attacker, keys.cmd)
        t_end = time.monotonic() + 60 * args.minutes
        next_fault = time.monotonic() + 5.0
        window = (time.monotonic(), rec.latest().loop["ticks"])
        damaged = bytearray(encode(CommandPacket(int(ALL_VALID), 9, 0, 1, 0)))
        damaged[-1] ^= 0xFF  # a plain packet whose CRC fails
        bad = bytes(damaged)
        while time.monotonic() < t_end:
            now = time.monotonic()
            if procs["cockpit"].p.poll() is not None:  # the wave ended (or a kill): the next operator session
                start("cockpit")
            if rob.p.poll() is not None:
                checker.violate(now - checker.t0, "crash", f"the robot exited with {rob.p.returncode}")
                break
            if now - window[0] >= 10.0:
                ticks = rec.latest().loop["ticks"]
                window_rates.append((ticks - window[1]) / (now - window[0]))
                window = (now, ticks)
                memory.append((now - checker.t0, rss_mb(rob.p.pid)))
                print(f"\r{(now - checker.t0) / 60:4.1f} min  faults {sum(faults.values())}  "
                      f"violations {len(checker.violations)}  loop {window_rates[-1]:.1f} Hz  "
                      f"robot RSS {memory[-1][1]:.0f} MB", end="", flush=True)
            if now < next_fault:
                time.sleep(0.05)
                continue
            kind = rng.choice(["cut", "kill", "flood", "lease", "spoof", "video"])
            faults[kind] += 1
            before = rec.latest().counters
            if kind == "cut":
                p = procs["cockpit"].p
                if p.poll() is None:
                    os.kill(p.pid, signal.SIGSTOP)
                    time.sleep(rng.uniform(0.3, 2.5))
                    os.kill(p.pid, signal.SIGCONT)
            elif kind == "kill":
                procs["cockpit"].p.kill()
                procs["cockpit"].p.wait()
                start("cockpit")
            elif kind in ("flood", "spoof"):
                data = [bad] * 8000 if kind == "flood" else spoof_packets(rec.latest(), rng, 400)
                t0 = time.monotonic()
                for i, d in enumerate(data):
                    flood_pub.put(d)
                    if i % 40 == 39:  # 4 000 a second
                        time.sleep(max(0.0, t0 + (i + 1) / 4000 - time.monotonic()))
                expected_rejects += len(data)
                # Each one refused, to the packet: a plain one as unauthenticated, a tagged one as not
                # the holder's (when the epoch it copied has moved on) or as a forged tag. The cockpit
                # never sends a broken CRC, nor plain or mis-tagged packets, so none of these is its.
                reasons = ("crc",) if kind == "flood" else ("unauthenticated", "not_owner", "mac")

                def refused(s, reasons=reasons, before=before):
                    return sum(s.counters["rejected"][r] - before["rejected"][r] for r in reasons)

                got = rec.wait_for(lambda s: refused(s) >= len(data), timeout=5)
                time.sleep(0.2)
                if got is None or refused(rec.latest()) < len(data):
                    checker.violate(now - checker.t0, "uncounted",
                                    f"{kind}: {refused(rec.latest())} of {len(data)} refused as {'/'.join(reasons)}")
            elif kind == "lease":
                for _ in range(200):
                    op = rng.choice(["acquire", "release", "transfer", "engage", "reset", "status"])
                    req = LeaseRequest(op, rng.choice([COCKPIT_ID, rng.randrange(0, 65536)]), "storm",
                                       to=rng.randrange(0, 65536), secret=rng.randbytes(16), seed=rng.randrange(0, 100))
                    attacker.get(keys.lease, payload=req.to_bytes(), timeout=1.0)
                time.sleep(1.0)
                after = rec.latest()
                if after.lease_holder not in (COCKPIT_ID, None):
                    checker.violate(now - checker.t0, "lease", f"the lease went to {after.lease_holder}")
            elif kind == "video":
                procs["video"].stop()
                start("video")
            next_fault = time.monotonic() + rng.uniform(2.0, 6.0)
        print()
        stop.set()
        watcher.join(timeout=5)
        final = rec.latest()
        mem = [m for _, m in memory]
        half = len(mem) // 2
        result = {
            "machine": machine_info(), "minutes": args.minutes, "seed": args.seed,
            "faults": dict(faults), "faults_total": sum(faults.values()),
            "cockpit_sessions": runs["cockpit"], "video_sessions": runs["video"],
            "states_checked": checker.states, "modes": dict(checker.modes), "violations": len(checker.violations),
            "violation_list": checker.violations,
            "max_arm_target_step_rad_per_tick": checker.max_step, "slew_limit_rad_per_tick": MAX_VEL * TICK_S,
            "loop_hz": {"min": min(window_rates), "p50": float(np.median(window_rates)), "windows": len(window_rates)},
            "robot_rss_mb": {"first": mem[0], "last": mem[-1], "max": max(mem),
                             "first_half_mean": float(np.mean(mem[:half])), "second_half_mean": float(np.mean(mem[half:]))},
            "rejected_expected_from_bursts": expected_rejects, "counters_end": final.counters,
            "robot_alive": rob.p.poll() is None,
        }
        print(f"{sum(faults.values())} faults ({', '.join(f'{k} {v}' for k, v in sorted(faults.items()))}) in "
              f"{args.minutes:g} min; {len(checker.violations)} violations over {checker.states} states; loop "
              f"{result['loop_hz']['p50']:.1f} Hz median, {result['loop_hz']['min']:.1f} worst 10 s; robot RSS "
              f"{mem[0]:.0f} -> {mem[-1]:.0f} MB (max {max(mem):.0f}); {describe(machine_info())}")
        for v in checker.violations[:10]:
            print("  violation:", v)
        if args.json:
            args.json.write_text(json.dumps(result, indent=2))
        if args.plot:
            plot(args.plot, window_rates, memory)
        return 0 if not checker.violations else 1
    finally:
        stop.set()
        for p in procs.values():
            try:
                os.kill(p.p.pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
            p.stop()
        attacker.close()
        rec.close()
        rob.stop()


def plot(path: Path, rates: list[float], memory: list[tuple[float, float]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    t = [m[0] / 60 for m in memory]
    a.plot(t[: len(rates)], rates, marker=".")
    a.set_ylabel("control loop (Hz, 10 s)")
    a.set_ylim(0, 55)
    b.plot(t, [m[1] for m in memory], marker=".")
    b.set_ylabel("robot RSS (MB)")
    b.set_xlabel("minutes under faults")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
