"""Packets per second arriving at the robot with every cockpit device emulated.

    python bench/bench_devices.py [--duration 10] [--rates 300 500] [--json bench/results/devices.json]

Real processes, as an operator runs them: `homie-cockpit emulate` (14 XL330s with the
wire-time model at 1 Mbps and a 1 ms latency timer, two gloves at 300 Hz, the pedal box at
500 Hz, all on ptys, each in its own process), `homie-robot --sim`, and
`homie-cockpit --input rig` reading the emulated devices. Measured while the robot is in
teleop:

- accepted/s: from the robot's own state (its `accepted` counter over its clock);
- per group, at the robot's command key (a subscriber beside the robot): packets per
  second with ARMS_VALID / HANDS_VALID / LOCO_VALID set, and how many of those carried a
  new reading (arm or hand values that changed), i.e. the rate at which fresh device data
  reaches the robot.

Targets (the paper's): >= 263 Hz with arms valid, >= 293 Hz with hands valid.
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

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe, machine_info  # noqa: E402

from homie_common.keys import RobotKeys  # noqa: E402
from homie_common.packet import CommandPacket, Flag, decode  # noqa: E402
from homie_common.session import ZenohOptions, open_session  # noqa: E402
from homie_common.state import RobotState  # noqa: E402

TARGET_ARMS_HZ = 263.0
TARGET_HANDS_HZ = 293.0
BIN = Path(sys.executable).parent
# The operator waves slowly (from the zero pose the engage gate accepts) and flexes the fingers, on a loop.
# Every joint moves at least 0.4 rad/s (over 250 servo counts/s), so nearly every exoskeleton read is new.
SCRIPT = """\
0   left_arm=0,0,0,0,0,0,0 right_arm=0,0,0,0,0,0,0 left_glove=0 right_glove=0 pedals=0,0,0
1   left_arm=-0.4,0.4,0.4,0.5,0.4,0.4,-0.4 right_arm=-0.4,-0.4,-0.4,0.5,-0.4,0.4,0.4 left_glove=0.8 right_glove=0.8
2   left_arm=0,0,0,0,0,0,0 right_arm=0,0,0,0,0,0,0 left_glove=0 right_glove=0
2
loop
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class CommandCounter:
    """Counts, per group, the packets that reach the robot's command key and the new values among them."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.counting = False
        self.n = {"all": 0, "arms": 0, "hands": 0, "loco": 0, "arms_new": 0, "hands_new": 0}
        self._arms = self._hands = None

    def on_cmd(self, payload: bytes) -> None:
        p = decode(payload)
        if not isinstance(p, CommandPacket):
            return
        with self.lock:
            if not self.counting:
                return
            self.n["all"] += 1
            if p.flags & Flag.ARMS_VALID:
                self.n["arms"] += 1
                self.n["arms_new"] += p.arms != self._arms
                self._arms = p.arms
            if p.flags & Flag.HANDS_VALID:
                self.n["hands"] += 1
                self.n["hands_new"] += p.hands != self._hands
                self._hands = p.hands
            if p.flags & Flag.LOCO_VALID:
                self.n["loco"] += 1


def run_one(rate: float, seconds: float, workdir: Path, wire_ms: float) -> dict:
    port = free_port()
    logs = workdir / f"rate{rate:g}"
    logs.mkdir(parents=True, exist_ok=True)
    script = workdir / "operator.txt"
    script.write_text(SCRIPT)
    rig_file = logs / "rig.toml"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    procs = []

    def start(args, name):
        p = subprocess.Popen(args, stdout=open(logs / f"{name}.log", "wb"), stderr=subprocess.STDOUT, env=env)
        procs.append(p)
        return p

    states: list[RobotState] = []
    counter = CommandCounter()
    session = None
    try:
        emu = subprocess.Popen([str(BIN / "homie-cockpit"), "emulate", "--script", str(script), "--exo-wire-ms", str(wire_ms),
                                "--write-rig", str(rig_file)], stdout=subprocess.PIPE, stderr=open(logs / "emulate.log", "wb"),
                               env=env)
        procs.append(emu)
        paths = json.loads(emu.stdout.readline())
        start([str(BIN / "homie-robot"), "--sim", "--listen", f"tcp/127.0.0.1:{port}"], "robot")
        session = open_session(ZenohOptions(connect=[f"tcp/127.0.0.1:{port}"]))
        keys = RobotKeys("g1a")
        session.declare_subscriber(keys.state, lambda s: states.append(RobotState.from_bytes(s.payload.to_bytes())))
        session.declare_subscriber(keys.cmd, lambda s: counter.on_cmd(s.payload.to_bytes()))
        deadline = time.monotonic() + 60
        while not states and time.monotonic() < deadline:
            time.sleep(0.05)
        start([str(BIN / "homie-cockpit"), "--connect", f"tcp/127.0.0.1:{port}", "--input", "rig", str(rig_file),
               "--rate", str(rate)], "cockpit")
        while time.monotonic() < deadline and not (states and states[-1].mode == "teleop"):
            time.sleep(0.05)
        if not states or states[-1].mode != "teleop":
            raise RuntimeError(f"the robot never reached teleop; logs in {logs}")
        time.sleep(1.0)
        s0 = states[-1]
        with counter.lock:
            counter.counting = True
        time.sleep(seconds)
        with counter.lock:
            counter.counting = False
            n = dict(counter.n)
        s1 = states[-1]
    finally:
        if session is not None:
            session.close()
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
    device_rates = None
    for line in (logs / "cockpit.log").read_text(errors="replace").splitlines():
        if "device rates " in line:
            device_rates = json.loads(line.split("device rates ", 1)[1])  # the cockpit's own last report
    dt_robot = (s1.t_ns - s0.t_ns) / 1e9
    dt = seconds
    return {
        "cockpit_rate_hz": rate,
        "accepted_hz": (s1.counters["accepted"] - s0.counters["accepted"]) / dt_robot,
        "rejected": sum(s1.counters["rejected"].values()) - sum(s0.counters["rejected"].values()),
        "at_robot_key_hz": n["all"] / dt,
        "arms_valid_hz": n["arms"] / dt,
        "hands_valid_hz": n["hands"] / dt,
        "loco_valid_hz": n["loco"] / dt,
        "new_arm_values_hz": n["arms_new"] / dt,
        "new_hand_values_hz": n["hands_new"] / dt,
        "mode": s1.mode,
        "devices": sorted(paths),
        "device_rates_in_cockpit": device_rates,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--rates", type=float, nargs="+", default=[300.0, 500.0], help="cockpit send rates to try")
    ap.add_argument("--exo-wire-ms", type=float, default=1.0, help="latency timer of the emulated U2D2 (wire model on)")
    ap.add_argument("--json", type=Path, default=Path(__file__).parent / "results" / "devices.json")
    a = ap.parse_args()
    info = machine_info()
    print(f"machine: {describe(info)}")
    print(f"emulated: 14 XL330 at 1 Mbps (wire model, {a.exo_wire_ms:g} ms latency timer), 2 gloves at 300 Hz, "
          "pedals at 500 Hz, 921600 baud; homie-robot --sim on the same machine")
    print(f"{'send Hz':>8} {'accepted/s':>10} {'arms valid/s':>12} {'new arms/s':>10} {'hands valid/s':>13} "
          f"{'new hands/s':>11} {'loco valid/s':>12}")
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-devices-") as tmp:
        for rate in a.rates:
            r = run_one(rate, a.duration, Path(tmp), a.exo_wire_ms)
            rows.append(r)
            ok = "" if r["arms_valid_hz"] >= TARGET_ARMS_HZ and r["hands_valid_hz"] >= TARGET_HANDS_HZ else "  (below target)"
            print(f"{rate:>8.0f} {r['accepted_hz']:>10.1f} {r['arms_valid_hz']:>12.1f} {r['new_arm_values_hz']:>10.1f} "
                  f"{r['hands_valid_hz']:>13.1f} {r['new_hand_values_hz']:>11.1f} {r['loco_valid_hz']:>12.1f}{ok}", flush=True)
            if r["device_rates_in_cockpit"]:
                print("         device rates seen by the cockpit: " + ", ".join(
                    f"{k} {'/'.join(map(str, v['hz'])) if isinstance(v['hz'], list) else v['hz']} Hz"
                    for k, v in r["device_rates_in_cockpit"].items()))
    print(f"targets: arms valid >= {TARGET_ARMS_HZ:g}/s, hands valid >= {TARGET_HANDS_HZ:g}/s (HOMIE paper)")
    a.json.parent.mkdir(parents=True, exist_ok=True)
    a.json.write_text(json.dumps({"machine": info, "seconds": a.duration, "exo_wire_ms": a.exo_wire_ms,
                                  "targets": {"arms_valid_hz": TARGET_ARMS_HZ, "hands_valid_hz": TARGET_HANDS_HZ},
                                  "runs": rows}, indent=2) + "\n")
    print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
