"""The G1 over DDS on loopback: rates, latency, and what it costs in CPU.

    python bench/bench_g1_dds.py [--seconds 10] [--json bench/results/g1_dds.json]

1. Codec: encode + CRC and decode + CRC of one LowState_ / LowCmd_, homie's numpy layouts
   against the SDK's own serializer and CRC (in-process).
2. `homie-robot --sim --dds --harness` and an independent client written only with Unitree's
   SDK (tests/g1dds/sdk_client.py): the rt/lowstate rate it reads.
3. The same simulator traced, and a client that answers each rt/lowstate at once
   (bench/g1_dds_echo.py): state leg (written -> arrived), command leg (answered -> taken
   by the simulator's next physics step, i.e. at the PD), and the round trip.
4. The whole stack: the simulator, `homie-robot --backend unitree` with the shipped π_loco,
   a cockpit at 500 Hz moving the left arm: rt/lowcmd taken per second by the
   simulator, and the CPU of each process.

CLOCK_MONOTONIC is one clock for every process of a host, so the legs are exact.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.machine import describe, machine_info  # noqa: E402
from tests.conftest import free_port  # noqa: E402
from tests.e2e.procs import StateRecorder, console_script  # noqa: E402

TICK_S = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK_S


def pct(x, q) -> float:
    return round(float(np.percentile(x, q)), 3)


def codec() -> dict:
    from unitree_sdk2py.idl.default import unitree_hg_msg_dds__LowCmd_, unitree_hg_msg_dds__LowState_
    from unitree_sdk2py.idl.unitree_hg.msg.dds_ import LowCmd_, LowState_
    from unitree_sdk2py.utils.crc import CRC

    from homie_robot.g1dds import messages as m

    def per_call_us(fn, n=300) -> float:
        fn()
        t = time.perf_counter()
        for _ in range(n):
            fn()
        return round((time.perf_counter() - t) / n * 1e6, 1)

    crc, q = CRC(), np.linspace(-1, 1, 35)
    out = {}
    for name, make, cls, layout, field in (("LowState_", unitree_hg_msg_dds__LowState_, LowState_, m.LOW_STATE, "motor_state"),
                                           ("LowCmd_", unitree_hg_msg_dds__LowCmd_, LowCmd_, m.LOW_CMD, "motor_cmd")):
        sdk_msg, ours = make(), layout.new()

        def sdk_encode():
            for i in range(35):
                getattr(sdk_msg, field)[i].q = float(q[i])
            sdk_msg.crc = crc.Crc(sdk_msg)
            return sdk_msg.serialize()

        def our_encode():
            ours.set(field + ".q", q)
            return m.seal(ours).tobytes()

        wire = sdk_encode()

        def sdk_decode():
            msg = cls.deserialize(wire)
            return crc.Crc(msg) == msg.crc, [getattr(msg, field)[i].q for i in range(35)]

        def our_decode():
            msg = layout.parse(wire)
            return m.crc_ok(msg), msg.get(field + ".q")

        assert our_encode() == wire and sdk_decode()[0] and our_decode()[0]
        out[name] = {"sdk_encode_us": per_call_us(sdk_encode), "homie_encode_us": per_call_us(our_encode),
                     "sdk_decode_us": per_call_us(sdk_decode), "homie_decode_us": per_call_us(our_decode)}
    return out


def sim(domain: int, tmp: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([console_script("homie-robot"), "--sim", "--dds", "--dds-interface", "lo", "--dds-domain",
                             str(domain), "--dds-json", str(tmp / "sim.json"), *extra],
                            stdout=open(tmp / "sim.log", "w"), stderr=subprocess.STDOUT, start_new_session=True)


def stop(p: subprocess.Popen, tmp: Path | None = None) -> dict | None:
    p.send_signal(2)
    p.wait(timeout=30)
    return json.loads((tmp / "sim.json").read_text()) if tmp else None


def sdk_client(seconds: float) -> dict:
    tmp, domain = Path(tempfile.mkdtemp()), random.randint(1, 232)
    s = sim(domain, tmp, "--harness")
    try:
        out = subprocess.run([sys.executable, str(ROOT / "tests/g1dds/sdk_client.py"), str(domain), "lo", str(seconds),
                              "15", "-1.0"], capture_output=True, text=True, timeout=seconds * 2 + 60)
    finally:
        stop(s)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    return {"lowstate_hz": round(r["lowstate_hz"], 1), "moved_q": [round(r["first_q"], 3), round(r["last_q"], 3)]}


def round_trip(seconds: float) -> dict:
    tmp, domain = Path(tempfile.mkdtemp()), random.randint(1, 232)
    s = sim(domain, tmp, "--harness", "--dds-trace")
    try:
        time.sleep(2.0)
        c0, t0 = cpu_s(s.pid), time.monotonic()
        subprocess.run([sys.executable, str(ROOT / "bench/g1_dds_echo.py"), str(domain), str(seconds), str(tmp / "echo.json")],
                       check=True, timeout=seconds + 60)
        sim_cpu = (cpu_s(s.pid) - c0) / (time.monotonic() - t0)
    finally:
        trace = stop(s, tmp)
    echo = json.loads((tmp / "echo.json").read_text())
    written = dict(map(tuple, trace["trace_states"]))
    taken = {}
    for t_ns, q0 in trace["trace_commands"]:
        taken.setdefault(int(q0), t_ns)  # the first step that took the answer to tick q0
    state_leg, cmd_leg, rtt = [], [], []
    for tick, arrived, answered in echo["log"]:
        if tick in written and tick in taken:
            state_leg.append((arrived - written[tick]) / 1e3)
            cmd_leg.append((taken[tick] - answered) / 1e3)
            rtt.append((taken[tick] - written[tick]) / 1e3)
    ticks = [t for t, _, _ in echo["log"]]
    span_s = (echo["log"][-1][1] - echo["log"][0][1]) / 1e9
    return {"states_received_hz": round(len(ticks) / span_s, 1), "answered_and_taken": len(rtt),
            "states_answered": len(ticks),
            "state_leg_us": {"p50": pct(state_leg, 50), "p99": pct(state_leg, 99)},
            "command_leg_us": {"p50": pct(cmd_leg, 50), "p99": pct(cmd_leg, 99)},
            "round_trip_us": {"p50": pct(rtt, 50), "p99": pct(rtt, 99)},
            "cpu_core_fraction": {"sim": round(sim_cpu, 3), "echo_client": round(echo["cpu_core_fraction"], 3)}}


def whole_stack(seconds: float) -> dict:
    from homie_robot.loco.shipped import shipped_policy

    tmp, domain, port = Path(tempfile.mkdtemp()), random.randint(1, 232), free_port()
    s = sim(domain, tmp)
    robot = subprocess.Popen([console_script("homie-robot"), "--backend", "unitree", "--dds-interface", "lo",
                              "--dds-domain", str(domain), "--lowstate-timeout", "60", "--policy", str(shipped_policy()),
                              "--listen", f"tcp/127.0.0.1:{port}"], stdout=open(tmp / "robot.log", "w"),
                             stderr=subprocess.STDOUT, start_new_session=True)
    rec = StateRecorder(port)
    from homie_robot.g1dds.topics import LOWCMD
    from homie_robot.g1dds.transport import DdsNode

    node = DdsNode(domain, "lo")  # a third party on the wire, counting every rt/lowcmd the backend publishes
    arrivals: list[int] = []
    node.reader(LOWCMD, "LowCmd_", lambda _data, t_ns: arrivals.append(t_ns), depth=64)
    cockpit = None
    try:
        while rec.latest() is None:
            time.sleep(0.05)
        script = tmp / "arms.txt"  # the left arm back and forth, longer than the measurement
        script.write_text("".join(f"{t} left_arm={'-0.3' if t % 4 else '-0.9'},0.3,0,1.0,0,0,0\n"
                                  for t in range(0, int(seconds) + 12, 2)))
        cockpit = subprocess.Popen([console_script("homie-cockpit"), "--connect", f"tcp/127.0.0.1:{port}", "--rate", "500",
                                    "--input", "script", str(script)], stdout=subprocess.DEVNULL,
                                   stderr=subprocess.STDOUT, start_new_session=True)
        time.sleep(3.0)
        before = json.loads(json.dumps({"sim": cpu_s(s.pid), "robot": cpu_s(robot.pid), "cockpit": cpu_s(cockpit.pid)}))
        n0, t0, a0 = rec.latest().counters.get("accepted", 0), time.monotonic(), len(arrivals)
        time.sleep(seconds)
        dt = time.monotonic() - t0
        window = np.diff(arrivals[a0:]) / 1e6
        cpu = {k: round((cpu_s(p.pid) - before[k]) / dt, 3) for k, p in (("sim", s), ("robot", robot), ("cockpit", cockpit))}
        accepted = rec.latest().counters.get("accepted", 0) - n0
        modes = sorted({st.mode for st in rec.snapshot()})
    finally:
        node.close()
        rec.close()
        if cockpit is not None:
            cockpit.terminate()
            cockpit.wait(timeout=30)
        robot.terminate()
        robot.wait(timeout=30)
        summary = stop(s, tmp)
    return {"lowcmd_published_hz": round((len(window) + 1) / dt, 1),
            "lowcmd_interval_ms": {"p50": pct(window, 50), "p99": pct(window, 99), "max": round(float(window.max()), 3)},
            "lowcmd_taken_per_sim_s": round(summary["commands"] / summary["sim_time_s"], 1),
            "sim_steps_per_sim_s": round(summary["steps"] / summary["sim_time_s"], 1), "bad_crc": summary["bad_crc"],
            "sim_overruns": summary["overruns"], "cockpit_packets_accepted_per_s": round(accepted / dt, 1),
            "cpu_core_fraction": cpu, "robot_modes_seen": modes,
            "pelvis_lowest_free": summary["pelvis_lowest_free"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--json")
    args = ap.parse_args()
    info = machine_info()
    print(describe(info))
    result = {"machine": info, "codec": codec()}
    for name, us in result["codec"].items():
        print(f"{name}: encode+CRC SDK {us['sdk_encode_us']} us, homie {us['homie_encode_us']} us; "
              f"decode+CRC SDK {us['sdk_decode_us']} us, homie {us['homie_decode_us']} us")
    result["sdk_client"] = sdk_client(args.seconds)
    print(f"independent SDK client: rt/lowstate at {result['sdk_client']['lowstate_hz']} Hz, "
          f"motor 15 {result['sdk_client']['moved_q'][0]} -> {result['sdk_client']['moved_q'][1]} rad (target -1.0)")
    rt = result["round_trip"] = round_trip(args.seconds)
    print(f"echo client: states at {rt['states_received_hz']} Hz; state leg p50 {rt['state_leg_us']['p50']} us "
          f"p99 {rt['state_leg_us']['p99']} us; command leg (to the PD) p50 {rt['command_leg_us']['p50']} us "
          f"p99 {rt['command_leg_us']['p99']} us; round trip p50 {rt['round_trip_us']['p50']} us "
          f"p99 {rt['round_trip_us']['p99']} us; CPU sim {rt['cpu_core_fraction']['sim']}, "
          f"client {rt['cpu_core_fraction']['echo_client']} of a core")
    ws = result["whole_stack"] = whole_stack(args.seconds)
    print(f"whole stack: rt/lowcmd published at {ws['lowcmd_published_hz']} Hz (interval p50 "
          f"{ws['lowcmd_interval_ms']['p50']} ms, p99 {ws['lowcmd_interval_ms']['p99']} ms, max "
          f"{ws['lowcmd_interval_ms']['max']} ms), taken {ws['lowcmd_taken_per_sim_s']}/s of sim time, physics "
          f"{ws['sim_steps_per_sim_s']} steps/s, {ws['sim_overruns']} overruns, bad CRC {ws['bad_crc']}; "
          f"cockpit packets accepted {ws['cockpit_packets_accepted_per_s']}/s; CPU (of a core) {ws['cpu_core_fraction']}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
