"""The Wi-Fi link emulator's figures, and how soon the robot holds when the link is cut.

    python bench/bench_linkemu.py [--trials 20] [--json bench/results/linkemu.json]   (as root)

Needs root and /dev/net/tun (homie_linkemu). The tests (tests/linkemu/test_linkemu.py,
tests/e2e/test_wifi_link.py) check that each feature is there with floors only: the delay
is at least what was set, a cap drops what does not fit, every cut ends in hold. The values,
which a busy machine stretches, are measured here:

- RTT through a clean link (the relay's own cost), wifi-good's RTT, one-way median and IQR;
- a 20 ms delay on cockpit->robot only: both directions' one-way medians;
- throughput offering 20 Mbit/s through an 8 Mbit/s cap, and through a clean link;
- link cut to the robot's first state in hold (from the last command it accepted), over
  `--trials` cuts with `homie-robot --sim` and a scripted cockpit in the two namespaces.
Probes: tests/linkemu/udp_probe.py (standard library only, monotonic clock across namespaces).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from machine import describe, machine_info  # noqa: E402

from homie_linkemu import LinkEmulator, LinkProfile, unavailable_reason  # noqa: E402

ROOT = HERE.parent
PROBE = ROOT / "tests" / "linkemu" / "udp_probe.py"
STATE_DUMP = ROOT / "tests" / "e2e" / "state_dump.py"
DEPLOY = ROOT / "deploy" / "zenoh"
BIN = Path(sys.executable).parent
PORT = 9500
OVERHEAD = 28  # IPv4 + UDP headers


def probe(link: LinkEmulator, ns: str, mode: str, *args: object, server: bool = False):
    argv = [sys.executable, str(PROBE), mode, *map(str, args)]
    p = link.run_in(ns, argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if server:
        if p.stdout.readline().strip() != "ready":
            raise RuntimeError(f"{mode} did not start: {p.stderr.read()}")
        return p
    out, err = p.communicate(timeout=120)
    if p.returncode != 0:
        raise RuntimeError(err)
    return json.loads(out)


def ping(link, n: int, interval: float) -> list[float]:
    probe(link, "robot", "echo", "--bind", f"{link.names.addr('robot')}:{PORT}", server=True)
    got = probe(link, "cockpit", "ping", "--to", f"{link.names.addr('robot')}:{PORT}", "--count", n, "--interval", interval)
    return [rtt for _, rtt in got["replies"]]


def one_way(link, n: int, interval: float, frm="cockpit", to="robot", size=64, port=PORT + 1) -> dict:
    sink = probe(link, to, "sink", "--bind", f"{link.names.addr(to)}:{port}", "--idle", 1.0, server=True)
    probe(link, frm, "blast", "--to", f"{link.names.addr(to)}:{port}", "--count", n, "--interval", interval, "--size", size)
    out, _ = sink.communicate(timeout=60)
    return json.loads(out)


def mbit(got: dict, size: int) -> float:
    return (got["count"] - 1) * (size + OVERHEAD) * 8 / got["span_s"] / 1e6 if got["count"] > 1 else 0.0


def link_figures() -> dict:
    r = {}
    with LinkEmulator("clean") as link:
        rtt = ping(link, 200, 0.005)
        r["clean_rtt_ms"] = {"median": statistics.median(rtt), "p99": float(np.percentile(rtt, 99))}
        size, interval = 1200, (1200 + OVERHEAD) * 8 / 20e6
        r["clean_mbit_at_20_offered"] = mbit(one_way(link, int(2.0 / interval), interval, size=size), size)
    with LinkEmulator("wifi-good", seed=1) as link:
        rtt = ping(link, 200, 0.01)
        owd = one_way(link, 200, 0.01)["owd_ms"]
        q1, med, q3 = statistics.quantiles(owd, n=4)
        r["wifi_good"] = {"rtt_median_ms": statistics.median(rtt), "one_way_median_ms": med, "one_way_iqr_ms": q3 - q1}
    with LinkEmulator("clean") as link:
        link.set_profile(LinkProfile(delay_ms=20.0), direction="c2r")
        c2r = statistics.median(one_way(link, 100, 0.005)["owd_ms"])
        r2c = statistics.median(one_way(link, 100, 0.005, frm="robot", to="cockpit", port=PORT + 2)["owd_ms"])
        r["c2r_20ms"] = {"c2r_median_ms": c2r, "r2c_median_ms": r2c}
    with LinkEmulator(LinkProfile(rate_mbit=8.0)) as link:
        size, interval = 1200, (1200 + OVERHEAD) * 8 / 20e6
        r["cap8_mbit_at_20_offered"] = mbit(one_way(link, int(2.0 / interval), interval, size=size), size)
    return r


def zenoh_config(src: str, dst: Path, addr: str) -> Path:
    text = (DEPLOY / src).read_text().replace("robot.local", addr).replace("0.0.0.0", addr)
    dst.write_text(text.replace("transport: {", "transport: {\n    shared_memory: { enabled: false },", 1))
    return dst


def states_after(path: Path, t_ns: int) -> list[dict]:
    if not path.exists():
        return []
    return [s for s in (json.loads(x) for x in path.read_text().splitlines() if x.endswith("}")) if s["t_ns"] >= t_ns]


def wait_mode(path: Path, mode: str, after_ns: int, timeout: float = 30.0) -> dict:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        hit = next((s for s in states_after(path, after_ns) if s["mode"] == mode), None)
        if hit is not None:
            return hit
        time.sleep(0.02)
    raise RuntimeError(f"no {mode} within {timeout} s")


def cut_to_hold(trials: int, work: Path) -> list[float]:
    with LinkEmulator("wifi-good", seed=3) as link:
        addr = link.names.robot_addr
        dump = work / "states.jsonl"
        (work / "dump.json5").write_text('{ mode: "peer", scouting: { multicast: { enabled: false } } }')
        script = work / "slow.txt"
        script.write_text("\n".join(f"{t} left_arm={0.15 * np.sin(t / 3):.3f},0,0,0.3,0,0,0" for t in range(600)) + "\n")
        logs = [open(work / f"{n}.log", "wb") for n in ("robot", "dump", "cockpit")]
        link.run_in("robot", [str(BIN / "homie-robot"), "--sim", "--zenoh-config",
                              str(zenoh_config("robot-udp-commands.json5", work / "robot.json5", addr)), "--engage-ramp", "0.3"],
                    stdout=logs[0], stderr=subprocess.STDOUT)
        link.run_in("robot", [sys.executable, str(STATE_DUMP), f"tcp/{addr}:7447", "g1a", str(dump), str(work / "dump.json5")],
                    stdout=logs[1], stderr=subprocess.STDOUT)
        link.run_in("cockpit", [str(BIN / "homie-cockpit"), "--zenoh-config",
                                str(zenoh_config("cockpit-udp-commands.json5", work / "cockpit.json5", addr)),
                                "--input", "script", str(script), "--lease-wait", "60"], stdout=logs[2], stderr=subprocess.STDOUT)
        wait_mode(dump, "teleop", 0, timeout=120)
        held_ms = []
        for _ in range(trials):
            t_cut = time.time_ns()
            link.cut(True)
            held = wait_mode(dump, "hold", t_cut)
            held_ms.append((held["t_ns"] - held["cmd"]["t_recv_ns"]) / 1e6)
            time.sleep(0.1)
            link.cut(False)
            wait_mode(dump, "teleop", time.time_ns())
        for f in logs:
            f.close()
    return held_ms


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20, help="link cuts (default 20)")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    if (why := unavailable_reason()) is not None:
        print(f"the link emulator cannot run here: {why}")
        return 2
    info = machine_info()
    print(f"machine: {describe(info)}")
    r = link_figures()
    wg, asym = r["wifi_good"], r["c2r_20ms"]
    print(f"clean: RTT median {r['clean_rtt_ms']['median']:.3f} ms, p99 {r['clean_rtt_ms']['p99']:.3f} ms; "
          f"{r['clean_mbit_at_20_offered']:.1f} Mbit/s of 20 offered")
    print(f"wifi-good (3 ± 2 ms, 1 % loss): RTT median {wg['rtt_median_ms']:.2f} ms, one way median "
          f"{wg['one_way_median_ms']:.2f} ms, IQR {wg['one_way_iqr_ms']:.2f} ms")
    print(f"20 ms on cockpit->robot only: c2r median {asym['c2r_median_ms']:.2f} ms, r2c {asym['r2c_median_ms']:.3f} ms")
    print(f"8 Mbit/s cap: {r['cap8_mbit_at_20_offered']:.2f} Mbit/s (IP) of 20 offered")
    with tempfile.TemporaryDirectory(prefix="bench-linkemu-") as tmp:
        held = cut_to_hold(a.trials, Path(tmp))
    r["cut_to_hold_ms"] = {"median": float(np.median(held)), "worst": float(max(held)), "trials": held}
    print(f"link cut -> hold (wifi-good, homie-robot --sim): median {np.median(held):.1f} ms, worst of {a.trials} "
          f"{max(held):.1f} ms")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"machine": info, **r}, indent=2) + "\n")
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
