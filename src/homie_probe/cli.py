"""`homie-probe latency|video|rates`: measure a running robot's command and video paths from the outside."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from homie_cli.commands import console
from homie_common.keys import check_id
from homie_common.session import DEFAULT_ENDPOINT, SessionError, ShutdownSignal, ZenohOptions, add_zenoh_args, open_session
from homie_probe.latency import probe_latency
from homie_probe.rates import probe_rates
from homie_probe.video import probe_video


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="homie-probe", description=__doc__)
    p.add_argument("what", choices=("latency", "video", "rates"))
    p.add_argument("--robot", default="g1a")
    p.add_argument("--camera", default="head", help="video: which camera (default head)")
    p.add_argument("--duration", type=float, default=10.0,
                   help="seconds to listen (default 10; with --count, the most it waits)")
    p.add_argument("--count", type=int, help="stop after this many echoed packets / frames / command packets")
    p.add_argument("--json", type=Path, help="write the figures as JSON")
    p.add_argument("--plot", type=Path, help="histograms and a time series (PNG)")
    add_zenoh_args(p, role_default=DEFAULT_ENDPOINT)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        check_id("robot", args.robot)
        zopts = ZenohOptions.from_args(args, default_connect=DEFAULT_ENDPOINT)
        shutdown = ShutdownSignal().install()
        session = open_session(zopts)
    except (SessionError, ValueError) as exc:
        print(f"homie-probe: error: {exc}", file=sys.stderr)
        return 2
    try:
        if args.what == "latency":
            probe = probe_latency(session, args.robot, args.duration, shutdown.event, args.count)
            result = probe.report()
            print_latency(result)
            if args.plot:
                plot_latency(probe, result, args.plot)
        elif args.what == "video":
            vprobe, result = probe_video(session, args.robot, args.camera, args.duration, shutdown.event, args.count)
            print_video(result)
            if args.plot:
                plot_video(vprobe, result, args.plot)
        else:
            rprobe, waited = probe_rates(session, args.robot, args.duration, shutdown.event, args.count)
            result = rprobe.report(waited)
            print(json.dumps(result, indent=2))
            if args.plot:
                plot_rates(rprobe, args.plot)
    finally:
        session.close()
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
    return 0 if "error" not in result else 1


def print_latency(r: dict) -> None:
    if "error" in r:
        print(f"homie-probe: {r['error']}", file=sys.stderr)
        return
    def line(name: str, d: dict) -> None:
        if d:
            print(f"{name:34s} p50 {d['p50']:9.1f}  p95 {d['p95']:9.1f}  p99 {d['p99']:9.1f}  max {d['max']:9.1f} µs  (n {d['n']})")
    c = r["clock_offset_us"]
    if c.get("same_clock"):
        print(f"clock offset robot - here: 0 (the robot runs on this host's clock; the echoes alone would have "
              f"estimated {c['estimated']:.1f} µs)")
    else:
        told = "" if c["bound"] <= 100 else ": cannot tell to 0.1 ms, one-way figures are uncertain by as much"
        print(f"clock offset robot - here: {c['median']:.1f} µs (IQR {c['iqr']:.1f}; the fastest echo bounds it to "
              f"{c['fastest_echo']:.1f} ± {c['bound']:.1f} µs{told})")
    line("one way (offset corrected)", r["one_way_us"])
    line("round trip", r["rtt_us"])
    line("received -> validated", r["received_to_validated_us"])
    line("validated -> applied to PD", r["validated_to_applied_us"])
    line("robot t_recv - t_send, all packets", r["robot_side_all_packets_us"])
    if r.get("delivery") is not None:
        print(f"delivery (accepted / sent, from seq): {100 * r['delivery']:.2f} %")


def print_video(r: dict) -> None:
    if "error" in r:
        print(f"homie-probe: {r['error']}", file=sys.stderr)
        return
    print(f"{r['frames']} frames, {r['fps']:.1f} fps, {r['missed']} missed, {r['corrupt']} corrupt")
    for name, d in r["stages_ms"].items():
        if d:
            print(f"{name.replace('_', ' '):26s} p50 {d['p50']:8.2f}  p95 {d['p95']:8.2f}  p99 {d['p99']:8.2f}  "
                  f"max {d['max']:8.2f} ms")
    st = r["pattern_stamp"]
    if st["checked"]:
        print(f"pattern stamp read from the pixels: {st['checked']} frames, {st['mismatch']} disagree with the metadata")


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plot", file=sys.stderr)
        return None
    return plt


def plot_video(probe, r: dict, path: Path) -> None:
    plt = _pyplot()
    if plt is None or "error" in r:
        return
    import numpy as np

    from homie_probe.video import STAGES

    rows = np.array(probe.rows)
    t = (np.array(probe.arrivals_ns) - probe.arrivals_ns[0]) / 1e9
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    bins = np.logspace(-2, 3, 80)
    for i, name in enumerate(STAGES):
        ax[0].hist(np.clip(rows[:, i], 1e-2, None), bins=bins, histtype="step", label=name.replace("_", " "))
    ax[0].set_xscale("log"), ax[0].set_xlabel("ms"), ax[0].set_ylabel("frames"), ax[0].legend(fontsize=7)
    ax[1].plot(t, rows[:, -1], ".", ms=3)
    ax[1].set_xlabel("s"), ax[1].set_ylabel("glass to decoded (ms)")
    fig.suptitle(f"video: {r['fps']:.1f} fps, glass to decoded p95 {r['stages_ms']['glass_to_decoded']['p95']:.1f} ms")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)


def plot_rates(probe, path: Path) -> None:
    """Inter-arrival gaps per stream: histogram and time series (stalls show as spikes)."""
    plt = _pyplot()
    if plt is None:
        return
    import numpy as np

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    bins = np.logspace(-2, 3, 80)
    for name, st in probe.streams().items():
        t = np.array(st.arrivals, dtype=np.int64)
        if t.size < 3:
            continue
        gaps = np.diff(t) / 1e6
        ax[0].hist(np.clip(gaps, 1e-2, None), bins=bins, histtype="step", label=f"{name} ({t.size} msgs)")
        ax[1].plot((t[1:] - t[0]) / 1e9, gaps, ".", ms=2, label=name)
    ax[0].set_xscale("log"), ax[0].set_yscale("log"), ax[0].set_xlabel("gap between messages (ms)")
    ax[0].legend(fontsize=7)
    ax[1].set_yscale("log"), ax[1].set_xlabel("s"), ax[1].set_ylabel("gap (ms)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)


def plot_latency(probe, r: dict, path: Path) -> None:
    plt = _pyplot()
    if plt is None:
        return
    import numpy as np

    s = probe.samples
    one_way = [(x.t_recv - x.t_send) / 1e3 - r["clock_offset_us"]["median"] for x in s]
    applied = [(x.t_applied - x.t_send) / 1e3 - r["clock_offset_us"]["median"] for x in s if x.t_applied]
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    bins = np.logspace(1, 5, 80)
    ax[0].hist(one_way, bins=bins, histtype="step", label="sent -> received")
    ax[0].hist(applied, bins=bins, histtype="step", label="sent -> applied to PD")
    ax[0].set_xscale("log"), ax[0].set_xlabel("µs"), ax[0].legend(fontsize=8)
    ax[1].plot([(x.t_arrive - s[0].t_arrive) / 1e9 for x in s], one_way, ".", ms=2)
    ax[1].set_xlabel("s"), ax[1].set_ylabel("one way (µs)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)


entry = console(main)  # the console script: exits as soon as main returns (homie_cli.commands.exit_now)

if __name__ == "__main__":
    sys.exit(main())
