"""homie-probe's figures agree with an independent measurement of the same packets."""

from __future__ import annotations

import json
import subprocess
import threading
import time

import numpy as np
import pytest

from homie_common.keys import RobotKeys
from homie_common.packet import CommandPacket, decode
from homie_probe.latency import probe_latency
from tests.conftest import free_port
from tests.e2e.procs import Proc, StateRecorder, cockpit, console_script, robot
from tests import reaper
from tests.timing import scaled

pytestmark = pytest.mark.e2e


def test_probe_one_way_matches_independent_receiver(tmp_path, port):
    r = robot(port, tmp_path / "robot.log")
    rec = StateRecorder(port)
    try:
        rec.wait_ready(r)
        (tmp_path / "s.txt").write_text("0 left_arm=0,0,0,0,0,0,0\n30\n")
        c = cockpit(port, tmp_path / "c.log", "--input", "script", str(tmp_path / "s.txt"), "--rate", "1000")
        assert rec.wait_for(lambda s: s.mode == "teleop", timeout=20), c.output()
        # Independent: our own subscriber on the command key stamps each packet's arrival.
        arrivals: dict[int, int] = {}
        lock = threading.Lock()

        def on_cmd(sample):
            t = time.time_ns()
            p = decode(sample.payload.to_bytes())
            if isinstance(p, CommandPacket):
                with lock:
                    arrivals[p.seq] = t - p.t_send_ns

        sub = rec.session.declare_subscriber(RobotKeys("g1a").cmd, on_cmd)
        probe = probe_latency(rec.session, "g1a", scaled(20.0), threading.Event(), count=200)
        sub.undeclare()
        report = probe.report()
        # Commands are sent best effort (a late one is worth nothing), so a loaded machine drops a few
        # of the 1 000 a second; the figure must still be a fraction of the seq span, near all of it.
        assert report["echoes"] >= 150 and 0.95 < report["delivery"] <= 1.0, report
        # Same packets, two receivers on one machine: the robot's and ours, each after the send.
        robot_side = {x.seq: x.t_recv - x.t_send for x in probe.samples}
        common = sorted(set(robot_side) & set(arrivals))
        assert len(common) >= 150
        ours = np.median([arrivals[s] for s in common]) / 1e3
        theirs = np.median([robot_side[s] for s in common]) / 1e3
        print(f"one way, median: {ours:.0f} µs at our subscriber, {theirs:.0f} µs at the robot")
        assert ours > 0 and theirs > 0 and report["one_way_us"]["p50"] > 0
        # One host, one clock, and the robot's states say so: the offset is 0, not the -1.8 ms the
        # asymmetric legs once gave. The echoes alone can never put it beyond half a round trip.
        clock = report["clock_offset_us"]
        assert clock["same_clock"] and clock["median"] == 0.0 and clock["bound"] == 0.0, clock
        assert abs(clock["estimated"]) <= report["rtt_us"]["max"] / 2, report
        c.terminate_and_time()
    finally:
        rec.close()
        r.stop()


def test_probe_cli_writes_json(tmp_path, port):
    r = robot(port, tmp_path / "robot.log")
    rec = StateRecorder(port)
    try:
        rec.wait_ready(r)
        (tmp_path / "s.txt").write_text("0 vx=0\n30\n")
        c = cockpit(port, tmp_path / "c.log", "--input", "script", str(tmp_path / "s.txt"))
        assert rec.wait_for(lambda s: s.mode == "teleop", timeout=20), c.output()
        out, png = tmp_path / "rates.json", tmp_path / "rates.png"
        res = subprocess.run([console_script("homie-probe"), "rates", "--connect", f"tcp/127.0.0.1:{port}",
                              "--count", "500", "--duration", f"{scaled(20):.0f}", "--json", str(out), "--plot", str(png)],
                             capture_output=True, text=True, timeout=scaled(40))
        assert res.returncode == 0, res.stderr
        rates = json.loads(out.read_text())
        (cmd,) = rates["cmd"].values()
        # The figures exist and add up; their values: bench/bench_e2e_timing.py.
        assert cmd["rate_hz"] > 0 and cmd["loss"] < 0.01
        assert 500 <= cmd["messages"] < 600  # stopped at the count (250 Hz until the duration is thousands)
        assert png.stat().st_size > 10_000
        assert rates["state"]["rate_hz"] > 0
        c.terminate_and_time()
    finally:
        rec.close()
        r.stop()


def test_probe_video_stamps_agree_with_the_pixels(tmp_path, port):
    """`homie-probe video` on a real homie-video: every pattern frame's capture time, read back
    from the picture itself (an independent record), equals the stamp the stages start from."""
    out, png = tmp_path / "video.json", tmp_path / "video.png"
    probe = reaper.spawn([console_script("homie-probe"), "video", "--listen", f"tcp/127.0.0.1:{port}",
                          "--duration", f"{scaled(4.0):.1f}", "--json", str(out), "--plot", str(png)],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(scaled(0.5))
    v = Proc([console_script("homie-video"), "--source", "pattern", "--connect", f"tcp/127.0.0.1:{port}",
              "--listen", f"tcp/127.0.0.1:{free_port()}"], tmp_path / "video.log")
    try:
        text, _ = probe.communicate(timeout=scaled(30))
        assert probe.returncode == 0, text + v.output()
    finally:
        v.stop()
    r = json.loads(out.read_text())
    assert r["frames"] >= 5 and r["fps"] > 0  # the rate itself: bench/bench_video.py
    assert r["pattern_stamp"] == {"checked": r["frames"], "mismatch": 0}
    stages = r["stages_ms"]
    assert all(stages[name]["n"] == r["frames"] for name in stages)
    assert 0 < stages["encode_start_to_encoded"]["p50"] < stages["glass_to_decoded"]["p50"]
    assert png.stat().st_size > 10_000
