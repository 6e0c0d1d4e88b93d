"""The simulator's FPV as the operator sees it: frames shown per second in headless Chromium,
and capture -> shown, with `homie-robot --sim` running beside it.

    python bench/bench_fpv_page.py [--size 640x480] [--fps 30] [--seconds 20] [--json bench/results/fpv_page.json]

`homie-robot --sim` (shipped π_loco), `homie-video --source sim` at the given size and
rate, a cockpit holding the lease with `--web`, and Debian's Chromium (Playwright)
showing the page. The page reports the moment it painted each frame; the rate is the
frames it painted over `--seconds` after a warm-up, divided by the time between the first
and the last of them by the page's own clock; capture -> shown the percentiles of the last
300 (homie_cockpit.web.shown). The other counts (pushed to the page, published by the
camera) are divided by the time between two status requests, so they read a little low
(29.7-29.9 for the camera's 30.0 measured by a plain subscriber). Twice, in one run: the camera with its simplified
meshes (the default) and with the full ones (`HOMIE_CAMERA_MESHES=full`, as before).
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

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.machine import describe, machine_info  # noqa: E402
from tests.conftest import free_port  # noqa: E402
from tests.e2e.procs import StateRecorder, console_script  # noqa: E402

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--quality", type=int, default=80)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--warmup", type=float, default=8.0)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--runs", type=int, default=2, help="1: the simplified meshes only")
    a = ap.parse_args()
    runs = {name: one(a, meshes) for name, meshes in (("simplified", "simplified"), ("full", "full"))[:a.runs]}
    for name, r in runs.items():
        print(f"{name:10s} meshes, {a.size} at {a.fps:g} fps asked: {r['shown_fps']:.2f} fps shown in Chromium "
              f"({r['pushed_fps']:.1f} pushed to it, {r['published_fps']:.1f} published by the camera), "
              f"capture -> shown p50 {r['glass_to_shown_ms']['p50']} ms, p95 {r['glass_to_shown_ms']['p95']} ms; "
              f"robot at {r['robot_rtf_median']}x real time")
    print(f"on {describe(machine_info())}")
    if a.json:
        a.json.write_text(json.dumps({"machine": machine_info(), "size": a.size, "fps_asked": a.fps,
                                      "quality": a.quality, "runs": runs}, indent=2))
    return 0


def one(a, meshes: str) -> dict:
    import os

    from playwright.sync_api import sync_playwright

    os.environ["HOMIE_CAMERA_MESHES"] = meshes  # homie-video inherits it (homie_sim.lowpoly)
    port, web_port, tmp = free_port(), free_port(), Path(tempfile.mkdtemp())
    connect = ["--connect", f"tcp/127.0.0.1:{port}"]
    procs = [subprocess.Popen([console_script("homie-robot"), "--sim", "--listen", f"tcp/127.0.0.1:{port}"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)]
    rec = StateRecorder(port)
    try:
        while rec.latest() is None:
            time.sleep(0.1)
        procs.append(subprocess.Popen([console_script("homie-video"), "--source", "sim", "--size", a.size, "--fps",
                                       str(a.fps), "--quality", str(a.quality), "--json", str(tmp / "video.json"), *connect],
                                      stdout=subprocess.DEVNULL, stderr=open(tmp / "video.log", "w"), start_new_session=True))
        script = tmp / "long.txt"
        script.write_text("0 vx=0\n600\n")
        procs.append(subprocess.Popen([console_script("homie-cockpit"), *connect, "--input", "script", str(script),
                                       "--web", f"127.0.0.1:{web_port}", "--web-token", "bench-token-1"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=shutil.which("chromium") or "/usr/bin/chromium", args=ARGS)
            page = browser.new_page(viewport={"width": 1366, "height": 768})
            for _ in range(100):
                try:
                    page.goto(f"http://127.0.0.1:{web_port}/#token=bench-token-1")
                    break
                except Exception:  # noqa: BLE001 - not serving yet
                    time.sleep(0.2)
            status = lambda: page.request.get(f"http://127.0.0.1:{web_port}/status.json").json()  # noqa: E731
            time.sleep(a.warmup)
            s0, t0 = status(), time.monotonic()
            time.sleep(a.seconds)
            s1, t1 = status(), time.monotonic()
            rtf = [s.loop.get("rtf") for s in rec.snapshot()[-50 * int(a.seconds):] if s.loop.get("rtf")]
            browser.close()
    finally:
        for q in reversed(procs):
            q.terminate()
            q.wait(timeout=30)
        rec.close()
    video = json.loads((tmp / "video.json").read_text()) if (tmp / "video.json").exists() else {}
    shown = s1["video"]["shown"]
    fps = (shown["total"] - s0["video"]["shown"]["total"]) / (t1 - t0)
    pushed = (shown["pushed"] - s0["video"]["shown"]["pushed"]) / (t1 - t0)
    published = (s1["video"]["seq"] - s0["video"]["seq"]) / (t1 - t0)  # the camera's sequence numbers
    span_ms = shown["last_shown_ms"] - s0["video"]["shown"]["last_shown_ms"]
    by_page = (shown["total"] - s0["video"]["shown"]["total"]) * 1000.0 / span_ms
    return {"shown_fps": round(by_page, 2), "shown_fps_counted": round(fps, 1), "pushed_fps": round(pushed, 1),
            "published_fps": round(published, 1),
            "received_fps": s1["video"].get("fps"),
            "glass_to_shown_ms": shown.get("glass_to_shown_ms"),
            "glass_to_decoded_ms": s1["video"].get("glass_to_decoded_ms"),
            "robot_rtf_median": sorted(rtf)[len(rtf) // 2] if rtf else None,
            "camera": {k: video.get(k) for k in ("captured", "published", "replaced_before_encoding", "capture_overruns",
                                                 "empty_reads", "read_ms", "encode_ms")}}


if __name__ == "__main__":
    sys.exit(main())
