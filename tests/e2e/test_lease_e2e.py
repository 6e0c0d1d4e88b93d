"""Leases with real processes: refusal, kill -9, transfer, operator reclaim from a policy."""

from __future__ import annotations

import re
import subprocess
import threading
import time

import msgpack
import pytest

from homie_common.keys import RobotKeys
from tests.e2e.procs import StateRecorder, cockpit, console_script, robot
from tests import reaper
from tests.timing import scaled

pytestmark = pytest.mark.e2e
LONG = "0 vx=0 left_arm=0,0,0,0,0,0,0 right_arm=0,0,0,0,0,0,0\n120\n"


@pytest.fixture
def live_robot(tmp_path, port):
    proc = robot(port, tmp_path / "robot.log", "--policy", "none")  # in the harness: damping must not drop it
    rec = StateRecorder(port)
    events: list[dict] = []
    lock = threading.Lock()

    def on_event(sample):
        with lock:
            events.append(msgpack.unpackb(sample.payload.to_bytes()))

    sub = rec.session.declare_subscriber(RobotKeys("g1a").lease_events, on_event)
    try:
        rec.wait_ready(proc)
        yield proc, rec, events
    finally:
        sub.undeclare()
        rec.close()
        proc.stop()


def lease_cli(port, *args, timeout=20):
    return subprocess.run(
        [console_script("homie-cockpit"), "lease", *args, "--connect", f"tcp/127.0.0.1:{port}"],
        capture_output=True, text=True, timeout=scaled(timeout), stdin=subprocess.DEVNULL,
    )


def test_second_cockpit_refused_and_counted_then_kill_frees_the_lease(live_robot, tmp_path, port):
    robot_proc, rec, events = live_robot
    (tmp_path / "s.txt").write_text(LONG)
    a = cockpit(port, tmp_path / "a.log", "--input", "script", str(tmp_path / "s.txt"), "--source-id", "11")
    assert rec.wait_for(lambda s: s.mode == "teleop" and s.lease_holder == 11, timeout=20), a.output()
    b = cockpit(port, tmp_path / "b.log", "--input", "script", str(tmp_path / "s.txt"), "--source-id", "22")
    assert b.wait(timeout=20) == 3 and "refused the lease" in b.output()
    assert rec.wait_for(lambda s: s.counters["lease"]["refused"] >= 1, timeout=2)

    t_kill = time.time_ns()
    a.p.kill()
    freed = rec.wait_for(lambda s: s.lease_holder is None, timeout=2)
    assert freed is not None
    lapse = next(e for e in events if e["holder"] is None)
    # Freed by the liveliness DELETE (the kernel closes the socket), after the kill; how soon
    # (well under the lease's 1 s silence timeout): bench/bench_e2e_timing.py.
    print(f"kill -9 of the holder -> lease free in {(lapse['t_ns'] - t_kill) / 1e6:.1f} ms")
    assert lapse["t_ns"] > t_kill and "liveliness" in lapse["why"], lapse
    assert rec.wait_for(lambda s: s.mode == "hold", timeout=1)


def holding(port: int, source: int):
    """`homie-cockpit lease acquire` in the background, and the lease secret it printed."""
    holder = reaper.spawn(
        [console_script("homie-cockpit"), "lease", "acquire", "--source-id", str(source), "--connect", f"tcp/127.0.0.1:{port}"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, stdin=subprocess.DEVNULL,
    )
    line = holder.stdout.readline()
    match = re.search(r"lease secret ([0-9a-f]{32})", line)
    assert match, line
    return holder, match.group(1)


def test_transfer_hands_the_robot_to_a_waiting_cockpit(live_robot, tmp_path, port):
    _, rec, events = live_robot
    (tmp_path / "s.txt").write_text(LONG)
    a, secret = holding(port, 31)
    assert rec.wait_for(lambda s: s.lease_holder == 31, timeout=20)
    b = cockpit(port, tmp_path / "b.log", "--input", "script", str(tmp_path / "s.txt"), "--source-id", "32",
                "--wait-for-lease")
    time.sleep(scaled(1.0))  # b is up and waiting (it would have the lease already if it could take it)
    assert rec.latest().lease_holder == 31
    # Naming the holder is not enough (the audit's finding): the transfer needs its lease secret.
    r = lease_cli(port, "transfer", "--source-id", "31", "--to", "32", "--secret", "00" * 16)
    assert r.returncode == 1 and "lease secret" in r.stdout, r.stdout + r.stderr
    assert rec.latest().lease_holder == 31
    r = lease_cli(port, "transfer", "--source-id", "31", "--to", "32", "--secret", secret)
    assert r.returncode == 0 and '"holder": 32' in r.stdout, r.stdout + r.stderr
    assert rec.wait_for(lambda s: s.mode == "teleop" and s.lease_holder == 32, timeout=10), b.output()
    # The old holder keeps sending but cannot move the robot: counted as not_owner.
    assert rec.wait_for(lambda s: s.counters["rejected"]["not_owner"] > 10, timeout=3)
    assert any("transferred to 32" in e["why"] for e in events)
    a.terminate()
    a.wait(timeout=scaled(5))
    b.terminate_and_time()


def test_operator_reclaims_from_an_autonomous_holder(live_robot, tmp_path, port):
    _, rec, _ = live_robot
    (tmp_path / "s.txt").write_text(LONG)
    policy = cockpit(port, tmp_path / "p.log", "--input", "script", str(tmp_path / "s.txt"), "--source-id", "41", "--auto")
    assert rec.wait_for(lambda s: s.mode == "auto" and s.lease_holder == 41 and s.lease_auto, timeout=20), policy.output()
    op = cockpit(port, tmp_path / "o.log", "--input", "script", str(tmp_path / "s.txt"), "--source-id", "42")
    assert rec.wait_for(lambda s: s.mode == "teleop" and s.lease_holder == 42, timeout=20), op.output()
    assert rec.latest().counters["lease"]["takeovers"] == 1
    # A policy cannot take it back from an operator.
    p2 = cockpit(port, tmp_path / "p2.log", "--input", "script", str(tmp_path / "s.txt"), "--source-id", "43", "--auto")
    assert p2.wait(timeout=20) == 3
    for p in (policy, op):
        p.terminate_and_time()


def test_lease_cli_status_acquire_damp_engage(live_robot, tmp_path, port):
    _, rec, _ = live_robot
    r = lease_cli(port, "status")
    assert r.returncode == 0 and '"holder": null' in r.stdout
    holder, secret = holding(port, 51)
    try:
        assert rec.wait_for(lambda s: s.lease_holder == 51 and s.mode == "teleop", timeout=20)
        # Anyone may stop the robot; only the holder may make it move again.
        assert lease_cli(port, "damp", "--source-id", "52").returncode == 0
        assert rec.wait_for(lambda s: s.mode == "damping" and "source 52 (a non-holder" in s.reason, timeout=2)
        assert lease_cli(port, "engage", "--source-id", "52", "--secret", secret).returncode == 1
        assert lease_cli(port, "engage", "--source-id", "51", "--secret", "ab" * 16).returncode == 1  # the id alone
        assert lease_cli(port, "engage", "--source-id", "51").returncode == 2  # needs --secret
        assert lease_cli(port, "engage", "--source-id", "51", "--secret", secret).returncode == 0
        assert rec.wait_for(lambda s: s.mode == "teleop", timeout=5)
        assert lease_cli(port, "damp", "--source-id", "51").returncode == 0
        assert rec.wait_for(lambda s: s.mode == "damping" and "(the holder" in s.reason, timeout=2)
        assert lease_cli(port, "engage", "--source-id", "51", "--secret", secret).returncode == 0
        assert rec.wait_for(lambda s: s.mode == "teleop", timeout=5)
        assert lease_cli(port, "release", "--source-id", "51", "--secret", "ab" * 16).returncode == 1
        assert rec.latest().lease_holder == 51
        assert lease_cli(port, "release").returncode == 2  # needs --source-id
    finally:
        holder.terminate()
        holder.wait(timeout=scaled(5))
    assert rec.wait_for(lambda s: s.lease_holder is None, timeout=3)
