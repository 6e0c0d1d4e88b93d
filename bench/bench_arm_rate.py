"""Device -> PD target three ways, same machine, same run: arm targets applied once per tick
at the G1 model's own 500 Hz physics (the first path); before every 500 Hz physics step,
only the newest packet (session 17's default); before every physics step at 1 kHz, each
packet in turn while it is younger than 20 ms (the default now: `--physics-hz 1000
--arm-catch-up-ms 20`).

    python bench/bench_arm_rate.py [--seconds 20] [--rate 500] [--json bench/results/arm_rate.json]

For each path: `homie-robot --sim` (shipped π_loco), a cockpit playing the wave script at
`--rate` Hz. The figures: how many of the driving cockpit's packets had their arm values
reach the PD (`applied`) and how many between those never did (`missed`, by sequence
number: overtaken by a newer one, refused or lost); sent -> PD target of every applied
packet (the robot's `applied_samples_us`, one host, one clock); the cockpit's own device
-> sent. The echo-based "device -> PD target" of the page is shown too: it sees one packet
per state, the newest at the state's moment, which at a fixed phase of the period is a
biased sample (it read 2.5 ms p50 where every packet's own figure was 0.1 ms).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import describe, machine_info  # noqa: E402
from tests.conftest import free_port  # noqa: E402
from tests.e2e.procs import StateRecorder, console_script  # noqa: E402


PATHS = {  # name -> the robot's flags
    "tick, 500 Hz": ["--no-arms-at-physics-rate", "--physics-hz", "500"],
    "newest, 500 Hz": ["--physics-hz", "500", "--arm-catch-up-ms", "0"],
    "in turn, 1 kHz": [],  # the defaults
}


def one(path: str, seconds: float, rate: float) -> dict:
    port = free_port()
    robot = subprocess.Popen([console_script("homie-robot"), "--sim", *PATHS[path], "--listen", f"tcp/127.0.0.1:{port}"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    rec = StateRecorder(port)
    out = Path(tempfile.mkdtemp()) / "cockpit.json"
    try:
        while rec.latest() is None:
            time.sleep(0.05)
        script = Path(tempfile.mkdtemp()) / "wave.txt"
        wave = Path(__file__).resolve().parents[1] / "src/homie_drive/scripts/wave.txt"
        lines = [ln for ln in wave.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
        script.write_text("\n".join(lines) + "\n")
        cockpit = subprocess.run([console_script("homie-cockpit"), "--connect", f"tcp/127.0.0.1:{port}", "--rate",
                                  str(rate), "--input", "script", "wave", "--json", str(out)],
                                 capture_output=True, text=True, timeout=seconds + 120)
        teleop = [s for s in rec.snapshot() if s.mode == "teleop"]
        first, last = teleop[0].counters, teleop[-1].counters
        applied_us = np.concatenate([s.applied_samples_us for s in teleop[1:] if s.applied_samples_us is not None])
        report = json.loads(out.read_text())
    finally:
        robot.terminate()
        robot.wait(timeout=30)
        rec.close()
    accepted = last["accepted"] - first["accepted"]
    applied = last.get("applied", 0) - first.get("applied", 0)
    missed = last.get("missed", 0) - first.get("missed", 0)
    cp = report["command_path"]
    st = cp["stages_ms"]
    ms = applied_us / 1000.0
    sent_to_pd = {"n": int(ms.size), "p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)),
                  "max": float(ms.max())}
    device_to_sent_p99 = st["sample_to_mapped"]["p99"] + st["mapped_to_sent"]["p99"]
    return {"rc": cockpit.returncode, "sent": report["sent"], "accepted": accepted, "applied": applied,
            "missed": missed, "applied_share": applied / max(1, applied + missed), "sent_to_pd_ms": sent_to_pd,
            "device_to_sent_p99_ms": device_to_sent_p99,
            "device_to_pd_p99_bound_ms": device_to_sent_p99 + sent_to_pd["p99"],
            "echoed": cp["n"], "echo_stages_ms": st}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    results = {}
    for path in PATHS:
        r = one(path, a.seconds, a.rate)
        results[path] = r
        sp, st = r["sent_to_pd_ms"], r["echo_stages_ms"]
        print(f"{path:15s}: {r['applied']} packets reached the PD, {r['missed']} between them did not "
              f"({100 * r['applied_share']:.2f} % reached); sent -> PD target p50 {sp['p50']:.2f} ms, p99 {sp['p99']:.2f} ms, "
              f"max {sp['max']:.2f}; device -> sent p99 {r['device_to_sent_p99_ms']:.2f} ms, so device -> PD p99 <= "
              f"{r['device_to_pd_p99_bound_ms']:.2f} ms (echo-sampled: p50 {st['sample_to_applied']['p50']:.2f}, "
              f"p99 {st['sample_to_applied']['p99']:.2f})")
    print(f"on {describe(machine_info())}")
    if a.json:
        a.json.write_text(json.dumps({"machine": machine_info(), "rate_hz": a.rate, "results": results}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
