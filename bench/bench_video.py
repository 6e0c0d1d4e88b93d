"""FPV video on loopback, with the real processes: delivered rate, glass-to-glass latency, cost.

    python bench/bench_video.py [--duration 10] [--sim-seconds 8] [--render-frames 40] \
        [--json bench/results/video.json] [--plot bench/results/video.png]

1. `homie-video --source pattern --size 640x480 --fps 30` publishes to this script's
   Zenoh session, where a `VideoReceiver` decodes every frame it gets. Per frame, from
   the attachment's stamps (one wall clock, one machine): glass to glass = t_decoded -
   t_capture, split into waiting for the encoder, JPEG encoding, and transport plus
   decoding; the JPEG size; and the seq gaps (frames lost after encoding). The
   pattern's own stamp is decoded from each image and must match the attachment.
2. The simulator camera: render time of `SimRenderer` at 640x480 in this process, and the
   rate `homie-video --source sim` actually delivers from a running `homie-robot --sim`.
Targets: >= 29 fps delivered, glass-to-glass p95 <= 50 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe, machine_info  # noqa: E402

from homie_common.session import ZenohOptions, open_session  # noqa: E402
from homie_common.video import ReceivedFrame, VideoReceiver  # noqa: E402
from homie_common.stamp import decode_pattern_stamp  # noqa: E402

BIN = Path(sys.executable).parent
SIZE = (640, 480)
FPS = 30.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pct(values, qs=(50, 95, 99, 100)) -> dict[str, float]:
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return {}
    return {("max" if q == 100 else f"p{q}"): float(np.percentile(a, q)) for q in qs}


def start(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(
        args, stdin=subprocess.DEVNULL, stdout=open(log, "wb"), stderr=subprocess.STDOUT,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )


def stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def stamp(f: ReceivedFrame, name: str) -> int:
    """A per-stage time: the receiver's own (t_decoded_ns) or one from the attachment."""
    v = getattr(f, name, None)
    return v if v is not None else getattr(f.meta, name)


def collect(rx_frames: list[ReceivedFrame], warmup_s: float, seconds: float) -> tuple[list[ReceivedFrame], float]:
    """Frames that arrived in the measuring window, after a warm-up; and the window's length."""
    time.sleep(warmup_s)
    t0 = time.time_ns()
    time.sleep(seconds)
    t1 = time.time_ns()
    return [f for f in list(rx_frames) if t0 <= f.t_decoded_ns < t1], (t1 - t0) / 1e9


def bench_pattern(seconds: float, quality: int, workdir: Path) -> dict:
    port = free_port()
    session = open_session(ZenohOptions(listen=[f"tcp/127.0.0.1:{port}"]))
    frames: list[ReceivedFrame] = []
    rx = VideoReceiver(session, "g1a", "head", on_frame=frames.append)
    stats_file = workdir / "pattern.json"
    proc = start(
        [str(BIN / "homie-video"), "--source", "pattern", "--size", f"{SIZE[0]}x{SIZE[1]}", "--fps", f"{FPS:g}",
         "--quality", str(quality), "--connect", f"tcp/127.0.0.1:{port}", "--json", str(stats_file)],
        workdir / "pattern.log",
    )
    try:
        if rx.wait_frame(30.0) is None:
            raise SystemExit(f"no frame from homie-video:\n{(workdir / 'pattern.log').read_text()}")
        window, dur = collect(frames, 1.0, seconds)
    finally:
        stop(proc)
        rx.close()
        session.close()
    service = json.loads(stats_file.read_text())
    stamps_ok = sum(
        1 for f in window if (s := decode_pattern_stamp(f.image)) is not None and s[1] == f.t_capture_ns
    )
    def ms(a: str, b: str) -> list[float]:
        return [(stamp(f, b) - stamp(f, a)) / 1e6 for f in window]

    seqs = [f.seq for f in window]
    sizes = [len(f.jpeg) for f in window]
    return {
        "size": list(SIZE),
        "fps_target": FPS,
        "quality": quality,
        "seconds": dur,
        "frames": len(window),
        "fps_delivered": len(window) / dur,
        "missed_in_window": int(seqs[-1] - seqs[0] + 1 - len(seqs)) if seqs else 0,
        "corrupt": rx.corrupt,
        "stamps_matching": stamps_ok,
        "glass_to_glass_ms": pct(ms("t_capture_ns", "t_decoded_ns")),
        "wait_for_encoder_ms": pct(ms("t_capture_ns", "t_encode_start_ns")),
        "encode_ms": pct(ms("t_encode_start_ns", "t_encoded_ns")),
        "transport_and_decode_ms": pct(ms("t_encoded_ns", "t_decoded_ns")),
        "bytes_per_frame": {"mean": float(np.mean(sizes)), **pct(sizes, (50, 95))},
        "service": {k: service[k] for k in ("captured", "published", "replaced_before_encoding", "capture_overruns")},
        "_latency_ms": ms("t_capture_ns", "t_decoded_ns"),
    }


def bench_render(n: int) -> dict:
    """SimRenderer alone at 640x480, the arms sweeping so every frame differs."""
    from homie_common.profiles import load_profile
    from homie_sim.render import SimRenderer, build_model

    profile = load_profile("g1")
    model = build_model(profile, *SIZE)
    rend = SimRenderer(model, *SIZE)
    q = model.qpos0.copy()
    q[2] = profile.standing_pelvis_height
    arm = [model.jnt_qposadr[model.joint(f"{s}_shoulder_pitch_joint").id] for s in ("left", "right")]
    times = []
    try:
        for i in range(n + 3):
            q[arm] = -0.8 * (i % 10) / 10
            t = time.perf_counter()
            rend.render(q)
            times.append((time.perf_counter() - t) * 1e3)
    finally:
        rend.close()
    times = times[3:]  # the first frames compile shaders and upload meshes
    return {"frames": n, "render_ms": pct(times, (50, 95)), "render_fps": 1e3 / float(np.mean(times))}


def bench_sim_pipeline(seconds: float, workdir: Path) -> dict:
    """What reaches a receiver from homie-robot --sim through homie-video --source sim."""
    robot_port, port = free_port(), free_port()
    robot = start([str(BIN / "homie-robot"), "--sim", "--listen", f"tcp/127.0.0.1:{robot_port}"], workdir / "robot.log")
    session = open_session(ZenohOptions(listen=[f"tcp/127.0.0.1:{port}"]))
    frames: list[ReceivedFrame] = []
    rx = VideoReceiver(session, "g1a", "head", on_frame=frames.append)
    stats_file = workdir / "sim.json"
    video = start(
        [str(BIN / "homie-video"), "--source", "sim", "--size", f"{SIZE[0]}x{SIZE[1]}", "--fps", f"{FPS:g}",
         "--connect", f"tcp/127.0.0.1:{robot_port}", "--connect", f"tcp/127.0.0.1:{port}",
         "--json", str(stats_file)],
        workdir / "sim.log",
    )
    try:
        if rx.wait_frame(60.0) is None:
            logs = "\n".join((workdir / n).read_text() for n in ("sim.log", "robot.log"))
            raise SystemExit(f"no sim frame:\n{logs}")
        window, dur = collect(frames, 2.0, seconds)
    finally:
        stop(video)
        stop(robot)
        rx.close()
        session.close()
    service = json.loads(stats_file.read_text())
    lat = [(f.t_decoded_ns - f.t_capture_ns) / 1e6 for f in window]
    state_age = [(f.t_capture_ns - f.meta.t_source_ns) / 1e6 for f in window if f.meta.t_source_ns]
    return {
        "fps_delivered": len(window) / dur,
        "frames": len(window),
        "glass_to_glass_ms": pct(lat, (50, 95)),
        "state_age_at_capture_ms": pct(state_age, (50, 95)),
        "read_ms_in_service": service["read_ms"],
        "bytes_per_frame_mean": float(np.mean([len(f.jpeg) for f in window])) if window else 0.0,
    }


def plot(res: dict, path: Path, machine: str) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plot (pip install -e '.[bench]')")
        return
    p = res["pattern"]
    fig, ax = plt.subplots(figsize=(7, 4))
    bins = np.linspace(0, max(60.0, max(p["_latency_ms"])), 120)
    ax.hist(p["_latency_ms"], bins=bins, histtype="stepfilled", alpha=0.7)
    ax.axvline(50, color="grey", linestyle="--", linewidth=1)
    ax.text(50.5, ax.get_ylim()[1] * 0.9, "50 ms target (p95)", color="grey", fontsize=8)
    g = p["glass_to_glass_ms"]
    ax.set_title(
        f"pattern 640x480 @30, q{p['quality']}: {p['fps_delivered']:.1f} fps delivered, "
        f"glass to glass p50 {g['p50']:.1f} ms, p95 {g['p95']:.1f} ms",
        fontsize=9,
    )
    ax.set_xlabel("t_decoded - t_capture (ms)")
    ax.set_ylabel("frames")
    notes = []
    if "render" in res:
        notes.append(f"sim camera render: {res['render']['render_fps']:.1f} fps")
    if "sim" in res:
        notes.append(f"sim camera delivered: {res['sim']['fps_delivered']:.1f} fps")
    if notes:
        ax.text(0.98, 0.75, "\n".join(notes), transform=ax.transAxes, ha="right", fontsize=8)
    fig.text(0.01, 0.01, machine, fontsize=7, color="grey")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"plot: {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="pattern measuring window (default 10)")
    ap.add_argument("--quality", type=int, default=80)
    ap.add_argument("--render-frames", type=int, default=40, help="sim frames rendered in process (0: skip)")
    ap.add_argument("--sim-seconds", type=float, default=8.0, help="sim pipeline window (0: skip)")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--plot", type=Path)
    a = ap.parse_args()
    res: dict = {}
    with tempfile.TemporaryDirectory() as d:
        print(f"pattern source, {SIZE[0]}x{SIZE[1]} at {FPS:g} fps, {a.duration:g} s ...", flush=True)
        res["pattern"] = bench_pattern(a.duration, a.quality, Path(d))
        if a.render_frames > 0:
            print(f"sim camera, {a.render_frames} frames rendered in process ...", flush=True)
            res["render"] = bench_render(a.render_frames)
        if a.sim_seconds > 0:
            print(f"sim camera through homie-robot --sim and homie-video, {a.sim_seconds:g} s ...", flush=True)
            res["sim"] = bench_sim_pipeline(a.sim_seconds, Path(d))
    info = machine_info()
    p = res["pattern"]
    print(f"\nmachine: {describe(info)}")
    print("| figure | result | target |")
    print("|---|---|---|")
    print(f"| frames delivered (pattern 640x480 @30, {p['seconds']:.0f} s) | {p['fps_delivered']:.2f} fps "
          f"({p['frames']} frames, {p['missed_in_window']} missed, {p['corrupt']} corrupt, "
          f"{p['stamps_matching']} stamps match) | >= 29 fps |")
    g = p["glass_to_glass_ms"]
    print(f"| glass to glass (t_decoded - t_capture) | p50 {g['p50']:.1f} ms, p95 {g['p95']:.1f} ms, "
          f"max {g['max']:.1f} ms | p95 <= 50 ms |")
    for label, k in (("waiting for the encoder", "wait_for_encoder_ms"), ("JPEG encode", "encode_ms"),
                     ("transport + decode", "transport_and_decode_ms")):
        print(f"| {label} | p50 {p[k]['p50']:.2f} ms, p95 {p[k]['p95']:.2f} ms | |")
    b = p["bytes_per_frame"]
    print(f"| JPEG size (quality {p['quality']}) | mean {b['mean'] / 1024:.1f} KiB, p95 {b['p95'] / 1024:.1f} KiB "
          f"({b['mean'] * p['fps_delivered'] * 8 / 1e6:.1f} Mbit/s) | |")
    if "render" in res:
        r = res["render"]
        print(f"| sim camera render 640x480 (in process) | {r['render_fps']:.1f} fps "
              f"(p50 {r['render_ms']['p50']:.0f} ms, p95 {r['render_ms']['p95']:.0f} ms) | |")
    if "sim" in res:
        s = res["sim"]
        print(f"| sim camera delivered (robot + video processes) | {s['fps_delivered']:.1f} fps, glass to glass "
              f"p50 {s['glass_to_glass_ms'].get('p50', float('nan')):.0f} ms | |")
    if a.plot:
        a.plot.parent.mkdir(parents=True, exist_ok=True)
        plot(res, a.plot, describe(info))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        clean = {k: {kk: vv for kk, vv in v.items() if not kk.startswith("_")} for k, v in res.items()}
        a.json.write_text(json.dumps({"machine": info, **clean}, indent=2))
        print(f"json: {a.json}")


if __name__ == "__main__":
    main()
