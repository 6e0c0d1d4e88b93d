"""Exoskeleton read rate: full 14-joint reads per second through `ExoArms`, per baud and method.

    python bench/bench_exo.py [--duration 3] [--json bench/results/exo.json]

The servo chain is the pty emulator in its own process with the wire-time model on
(bytes·10/baud, Return Delay Time 0, a 1 ms USB latency timer), so the figures are what
the bus allows, not what a pty allows. Also measured: the factory 16 ms latency timer,
the untimed pty (SDK + pty cost alone), and the CPU a plain read loop costs with the
stock SDK port (busy-polling) against homie's `WaitingPort` (select), and the factory Return
Delay Time (500 µs) with a 1 ms timer. Target: >= 300 Hz at 1 Mbps. The tests only check
that these reads succeed (tests/cockpit/devices/: test_exo_driver.py, test_exo_cli.py,
test_dxl_emulator.py); the rates are measured here.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from importlib import metadata
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe, machine_info  # noqa: E402

import dynamixel_sdk  # noqa: E402
from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, PacketHandler, PortHandler  # noqa: E402

from homie_cockpit.devices.dynamixel.emulator import EmulatorConfig, EmulatorProcess  # noqa: E402
from homie_cockpit.devices.dynamixel.exo import ExoArms, ExoConfig  # noqa: E402
from homie_cockpit.devices.dynamixel.motion import HornModel, through_horns, wave  # noqa: E402
from homie_cockpit.devices.dynamixel.port import open_port  # noqa: E402
from homie_cockpit.devices.dynamixel.wire import WireConfig  # noqa: E402

TARGET_HZ_1M = 300.0


def exo_rate(baud: int, method: str, latency_ms: float | None, seconds: float, rdt_us: int = 0) -> dict:
    """Reads/s of one bus of 14 servos through ExoArms (its reader thread), and CPU of this process."""
    wire = WireConfig(latency_ms) if latency_ms is not None else None
    config = EmulatorConfig.chain(14, baud=baud, wire=wire, return_delay_us=rdt_us)
    with EmulatorProcess(config, through_horns(wave(), HornModel.identity())) as emu:
        with ExoArms(ExoConfig.one_bus(emu.path, baud=baud, latency_timer_ms=latency_ms or 1, method=method)) as arms:
            reader = arms.readers[0]
            arms.wait_valid(2.0)
            time.sleep(0.3)  # settle
            n0, f0, t0, c0 = reader.reads, reader.failures, time.monotonic(), time.process_time()
            time.sleep(seconds)
            n1, f1, t1, c1 = reader.reads, reader.failures, time.monotonic(), time.process_time()
            used = reader.method_in_use
    return {
        "baud": baud, "method": used, "latency_timer_ms": latency_ms, "rdt_us": rdt_us, "hz": (n1 - n0) / (t1 - t0),
        "failures": f1 - f0, "reads": n1 - n0, "cpu_core_fraction": (c1 - c0) / (t1 - t0),
    }


def loop_cpu(stock: bool, seconds: float, method: str = "fast") -> dict:
    """A bare Sync / Fast Sync Read loop at 1 Mbps (wire model on): rate and CPU with either port."""
    with EmulatorProcess(EmulatorConfig.chain(14, wire=WireConfig(1.0))) as emu:
        if stock:
            port = PortHandler(emu.path)
            port.openPort()
            port.setBaudRate(1_000_000)
        else:
            port = open_port(emu.path, 1_000_000, 1.0)
        ph = PacketHandler(2.0)
        g = GroupSyncRead(port, ph, 132, 4)
        for i in range(1, 15):
            g.addParam(i)
        read = g.fastSyncRead if method == "fast" else g.txRxPacket
        n, t0, c0 = 0, time.monotonic(), time.process_time()
        while time.monotonic() - t0 < seconds:
            n += read() == COMM_SUCCESS
        t1, c1 = time.monotonic(), time.process_time()
        port.closePort()
    return {"port": "stock PortHandler" if stock else "WaitingPort", "method": method, "hz": n / (t1 - t0),
            "cpu_core_fraction": (c1 - c0) / (t1 - t0)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=3.0, help="measuring time per row (default 3)")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    info = machine_info()
    sdk = {
        "version": metadata.version("dynamixel-sdk"),
        "GroupSyncRead.fastSyncRead": hasattr(GroupSyncRead, "fastSyncRead"),
        "GroupFastSyncRead": hasattr(dynamixel_sdk, "GroupFastSyncRead"),
    }
    print(f"machine: {describe(info)}")
    print(f"dynamixel-sdk {sdk['version']}: GroupSyncRead.fastSyncRead {'yes' if sdk['GroupSyncRead.fastSyncRead'] else 'no'}, "
          f"GroupFastSyncRead class {'yes' if sdk['GroupFastSyncRead'] else 'no'}")
    print("14 x XL330 on one bus, emulated in its own process; Return Delay Time 0; reads through ExoArms")
    rows = []
    plan = [(b, m, 1.0) for b in (1_000_000, 4_000_000) for m in ("sync", "fast")]
    plan += [(1_000_000, "sync", 16.0), (1_000_000, "fast", None), (4_000_000, "fast", None)]
    plan = [(b, m, lt, 0) for b, m, lt in plan] + [(1_000_000, "fast", 1.0, 500)]  # factory RDT: docs/devices.md §1.7 ~104 Hz
    print(f"{'baud':>9} {'method':>6} {'latency timer':>14} {'RDT':>6} {'reads/s':>8} {'failed':>6} {'CPU':>5}")
    for baud, method, lt, rdt in plan:
        r = exo_rate(baud, method, lt, a.duration, rdt)
        rows.append(r)
        lt_s = f"{lt:g} ms" if lt is not None else "no wire model"
        flag = ""
        if baud == 1_000_000 and lt == 1.0 and rdt == 0:
            flag = "  (target >= 300: " + ("met)" if r["hz"] >= TARGET_HZ_1M else "MISSED)")
        print(f"{baud:>9} {r['method']:>6} {lt_s:>14} {rdt:>3} µs {r['hz']:>8.0f} {r['failures']:>6} "
              f"{r['cpu_core_fraction']:>5.0%}{flag}")
    print("bare read loop, 1 Mbps, 1 ms latency timer (the wire allows 333 Hz Sync, 500 Hz Fast):")
    loops = [loop_cpu(stock, min(a.duration, 2.0), m) for stock, m in ((True, "sync"), (True, "fast"), (False, "fast"))]
    for r in loops:
        print(f"  {r['port']:>18} {r['method']:>4}: {r['hz']:.0f} reads/s, {r['cpu_core_fraction']:.0%} of a core")
    result = {"machine": info, "sdk": sdk, "seconds": a.duration, "exo": rows, "loop_cpu": loops, "target_hz_1mbps": TARGET_HZ_1M}
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {a.json}")


if __name__ == "__main__":
    main()
