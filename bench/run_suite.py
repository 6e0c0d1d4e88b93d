"""The benchmark suite: the standard scenarios on loopback and through the link emulator.

    python bench/run_suite.py [--duration 20] [--out bench/results/suite]

Scenarios (commands at 1 kHz from a scripted cockpit to `homie-robot --sim`):
- loopback: one machine, default configuration;
- wifi-good: 3 ± 2 ms, 1 % loss (link emulator; needs root), the UDP-commands config;
- wifi-bad + video: 10 ± 8 ms, 5 % loss, 8 Mbit/s cap, with 640x480 30 fps video from
  the robot side to the cockpit side (needs homie-video); once as is, once with the
  cockpit putting each packet twice (`--copies 2`).
Latency is t_recv - t_send of every accepted packet (one host, one clock: exact);
delivery is accepted / sent. Writes `suite.md` (a markdown table), `suite.json` and
`suite.png` into --out.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from machine import describe, machine_info  # noqa: E402

BIN = Path(sys.executable).parent
DEPLOY = HERE.parent / "deploy" / "zenoh"
PORT = 7447


def script(seconds: float, path: Path) -> Path:
    lines = [f"{t} left_arm={0.2 * np.sin(t / 2):.3f},0,0,0.3,0,0,0" for t in range(int(seconds) + 1)]
    path.write_text("\n".join(lines) + "\n")
    return path


def run_commands(seconds: float, work: Path, spawn, robot_endpoint: str, robot_cfg: Path | None,
                 cockpit_cfg: Path | None, extra_robot_side=(), extra_cockpit_side=(), cockpit_args=()) -> dict:
    """Robot + collector on the robot side, cockpit on the cockpit side; returns the figures."""
    zr = ["--zenoh-config", str(robot_cfg)] if robot_cfg else ["--listen", robot_endpoint]
    zc = ["--zenoh-config", str(cockpit_cfg)] if cockpit_cfg else ["--connect", robot_endpoint]
    procs = [spawn("robot", [str(BIN / "homie-robot"), "--sim", *zr])]
    procs += [spawn(side, argv) for side, argv in extra_robot_side]
    time.sleep(3.0)
    out = work / "collected.json"
    collector = spawn("robot", [sys.executable, str(HERE / "suite" / "collect_state.py"), robot_endpoint, "g1a",
                                str(seconds + 90), str(out)])  # beside the robot: no link in between
    watchers = [spawn(side, argv) for side, argv in extra_cockpit_side]  # they end by themselves
    stats = work / "stats.json"
    cockpit = spawn("cockpit", [str(BIN / "homie-cockpit"), *zc, "--input", "script", str(script(seconds, work / "s.txt")),
                                "--rate", "1000", "--lease-wait", "30", "--json", str(stats), *cockpit_args])
    try:
        cockpit.wait(timeout=seconds + 60)
        time.sleep(1.5)  # the last state messages, with the last latency samples
        collector.terminate()
        for p in [collector, *watchers]:
            p.wait(timeout=30)
    finally:
        for p in [cockpit, collector, *watchers, *procs]:
            if p.poll() is None:
                p.terminate()
        for p in [cockpit, collector, *watchers, *procs]:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
    cockpit_stats = json.loads(stats.read_text())
    sent = cockpit_stats["sent"]
    got = json.loads(out.read_text())
    lat = np.array(got["latency_us"], dtype=float) / 1e3
    accepted = got["accepted"][1] - got["accepted"][0]
    return {
        "sent": sent,
        "accepted": accepted,
        "delivery": accepted / sent,
        "latency_ms": {q: float(np.percentile(lat, v)) for q, v in (("p50", 50), ("p99", 99), ("p99.9", 99.9), ("max", 100))},
        "watchdog_trips": got["watchdog_trips"],
        "robot_counters": got.get("counters"),
        "cockpit_links": cockpit_stats.get("links"),
        "_latency_ms": lat.tolist(),
    }


def local_spawn(logdir: Path):
    def spawn(_side: str, argv: list[str]) -> subprocess.Popen:
        log = open(logdir / f"{Path(argv[0]).name}-{time.monotonic_ns()}.log", "wb")
        return subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)

    return spawn


def loopback_video(seconds: float, work: Path) -> dict:
    endpoint = f"tcp/127.0.0.1:{PORT + 101}"
    cfg = work / "watch.json5"
    cfg.write_text(f'{{ mode: "peer", connect: {{ endpoints: ["{endpoint}"] }}, scouting: {{ multicast: {{ enabled: false }} }} }}')
    robot_side = [("robot", [str(BIN / "homie-video"), "--source", "pattern", "--connect", endpoint])]
    watch = [("cockpit", [sys.executable, str(HERE / "suite" / "watch_video.py"), str(cfg), str(seconds + 4),
                          str(work / "video.json")])]
    result = run_commands(seconds, work, local_spawn(work), endpoint, None, None, robot_side, watch)
    result["video"] = json.loads((work / "video.json").read_text())
    return result


def link_configs(link, work: Path) -> tuple[Path, Path]:
    addr = link.names.robot_addr
    out = []
    for name in ("robot-udp-commands.json5", "cockpit-udp-commands.json5"):
        text = (DEPLOY / name).read_text().replace("robot.local", addr).replace("0.0.0.0", addr)
        text = text.replace("transport: {", "transport: {\n    shared_memory: { enabled: false },", 1)
        p = work / name
        p.write_text(text)
        out.append(p)
    return out[0], out[1]


def emulated(profile: str, seconds: float, work: Path, video: bool, copies: int = 1) -> dict:
    from homie_linkemu import LinkEmulator, unavailable_reason

    reason = unavailable_reason()
    if reason:
        return {"skipped": reason}
    if video and shutil.which("homie-video", path=str(BIN)) is None:
        return {"skipped": "homie-video is not installed"}
    with LinkEmulator(profile, prefix="bs", subnet=78, seed=1) as link:
        robot_cfg, cockpit_cfg = link_configs(link, work)

        def spawn(side: str, argv: list[str]) -> subprocess.Popen:
            log = open(work / f"{side}-{Path(argv[0]).name}-{time.monotonic_ns()}.log", "wb")
            return link.run_in(side, argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)

        endpoint = f"tcp/{link.names.robot_addr}:{PORT}"
        robot_side, cockpit_side = [], []
        if video:
            robot_side = [("robot", [str(BIN / "homie-video"), "--source", "pattern", "--zenoh-config", str(cockpit_cfg)])]
            cockpit_side = [("cockpit", [sys.executable, str(HERE / "suite" / "watch_video.py"), str(cockpit_cfg),
                                         str(seconds + 4), str(work / "video.json")])]
        result = run_commands(seconds, work, spawn, endpoint, robot_cfg, cockpit_cfg, robot_side, cockpit_side,
                              cockpit_args=("--copies", str(copies)))
        if video and (work / "video.json").exists():
            result["video"] = json.loads((work / "video.json").read_text())
        result["link"] = link.stats().as_dict()
        return result


def table(results: dict, info: dict) -> str:
    rows = ["| scenario | commands sent | delivered | p50 | p99 | p99.9 | max | watchdog trips | FPV fps "
            "| FPV glass to decoded p50 / p95 |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in results.items():
        if "skipped" in r:
            rows.append(f"| {name} | skipped: {r['skipped']} | | | | | | |")
            continue
        q = r["latency_ms"]
        v = r.get("video") or {}
        g = v.get("glass_to_decoded_ms") or {}
        fpv = f"{v['fps']:.1f} | {g['p50']:.1f} / {g['p95']:.1f} ms" if g else "- | -"
        rows.append(f"| {name} | {r['sent']} | {100 * r['delivery']:.2f} % | {q['p50']:.2f} ms | {q['p99']:.2f} ms | "
                    f"{q['p99.9']:.2f} ms | {q['max']:.2f} ms | {r['watchdog_trips']} | {fpv} |")
    return f"Machine: {describe(info)}\n\n" + "\n".join(rows) + "\n"


def plot(results: dict, path: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(7, 4))
    bins = np.logspace(-2, 3, 100)
    for name, r in results.items():
        if "_latency_ms" in r:
            ax.hist(r["_latency_ms"], bins=bins, histtype="step", label=f"{name}: p99 {r['latency_ms']['p99']:.2f} ms")
    ax.set_xscale("log"), ax.set_yscale("log"), ax.set_xlabel("command latency (ms)"), ax.set_ylabel("packets")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--out", type=Path, default=HERE / "results" / "suite")
    ap.add_argument("--only", nargs="*", help="scenario names to run")
    ap.add_argument("--logs", type=Path, help="keep each scenario's process logs in LOGS/<scenario>/")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    scenarios = {
        "loopback": lambda w: run_commands(a.duration, w, local_spawn(w), f"tcp/127.0.0.1:{PORT + 100}", None, None),
        "loopback + video": lambda w: loopback_video(a.duration, w),
        "wifi-good": lambda w: emulated("wifi-good", a.duration, w, video=False),
        "wifi-good + video": lambda w: emulated("wifi-good", a.duration, w, video=True),
        "wifi-bad + video": lambda w: emulated("wifi-bad", a.duration, w, video=True),
        "wifi-bad + video, 2 copies": lambda w: emulated("wifi-bad", a.duration, w, video=True, copies=2),
    }
    results = {}
    for name, run in scenarios.items():
        if a.only and name not in a.only:
            continue
        print(f"running {name} for {a.duration:g} s ...", flush=True)
        if a.logs:
            work = a.logs / name.replace(" ", "").replace("+", "_")
            shutil.rmtree(work, ignore_errors=True)
            work.mkdir(parents=True)
            results[name] = run(work)
        else:
            with tempfile.TemporaryDirectory() as d:
                results[name] = run(Path(d))
    info = machine_info()
    md = table(results, info)
    print(md)
    (a.out / "suite.md").write_text(md)
    (a.out / "suite.json").write_text(json.dumps(
        {"machine": info, "seconds": a.duration,
         "results": {k: {x: y for x, y in v.items() if not x.startswith("_")} for k, v in results.items()}}, indent=2))
    plot(results, a.out / "suite.png")


if __name__ == "__main__":
    main()
