"""The whole loop with real processes: homie-robot --sim driven by homie-cockpit --input script."""

from __future__ import annotations

import json
import signal

import numpy as np
import pytest

from tests.e2e.procs import cockpit, watched_robot

pytestmark = pytest.mark.e2e

ZERO = "0,0,0,0,0,0,0"
POSE_A = ("-0.6,0.3,0.2,0.9,0.3,0.2,-0.2", "-0.6,-0.3,-0.2,0.9,-0.3,0.2,0.2")
POSE_B = ("-0.2,0.8,-0.3,1.3,-0.4,-0.3,0.3", "0.3,-0.5,0.4,0.6,0.5,-0.2,-0.3")
POSE_C = ("0.4,0.2,0.5,0.3,0,0.4,0", "-1.0,-0.2,0,1.0,0,0,0.4")
SCRIPT = f"""\
0.0 height=0.74 vx=0 yaw_rate=0 left_arm={ZERO} right_arm={ZERO} left_hand=open right_hand=open waist_yaw=0
0.5 left_arm={ZERO} right_arm={ZERO}
1.5 left_arm={POSE_A[0]} right_arm={POSE_A[1]}
3.0 left_arm={POSE_A[0]} right_arm={POSE_A[1]} left_hand=open right_hand=open
4.0 left_arm={POSE_B[0]} right_arm={POSE_B[1]} left_hand=closed right_hand=closed waist_yaw=0.3
5.5 left_arm={POSE_B[0]} right_arm={POSE_B[1]} left_hand=closed right_hand=closed
6.5 left_arm={POSE_C[0]} right_arm={POSE_C[1]} left_hand=open right_hand=closed
8.0
"""
# (script time window in which the pose has settled, left arm, right arm)
CHECKS = [(2.5, 2.95, POSE_A), (5.0, 5.45, POSE_B), (7.5, 7.95, POSE_C)]


def arm_vector(pose):
    return np.array([float(x) for side in pose for x in side.split(",")])


@pytest.fixture
def live_robot(tmp_path, port):
    with watched_robot(port, tmp_path / "robot.log") as running:
        yield running


def test_script_drives_arms_and_hands_then_robot_holds(live_robot, tmp_path, port, g1):
    robot_proc, rec = live_robot
    script = tmp_path / "poses.txt"
    script.write_text(SCRIPT)
    stats_file = tmp_path / "stats.json"
    cp = cockpit(port, tmp_path / "cockpit.log", "--input", "script", str(script), "--json", str(stats_file))
    assert cp.wait(timeout=40) == 0, cp.output()
    stats = json.loads(stats_file.read_text())
    assert stats["ended_by"] == "input" and stats["sent"] > 0  # at what rate: bench/bench_e2e_timing.py

    final = rec.wait_for(lambda s: s.mode == "hold", timeout=2.0)
    assert final is not None, f"robot never went to hold:\n{robot_proc.output()}"
    states = rec.snapshot()

    # Every packet sent was accepted (DROP on loopback may lose a handful), none rejected.
    counters = states[-1].counters
    assert counters["accepted"] <= stats["sent"]
    assert counters["accepted"] >= stats["sent"] - max(3, stats["sent"] // 1000), (counters, stats)
    assert sum(counters["rejected"].values()) == 0, counters["rejected"]

    # Arms settle on each key pose (within 0.05 rad), hands follow too.
    names = rec.joint_names
    assert names == g1.joint_names
    t0 = stats["first_send_ns"]
    for start, end, pose in CHECKS:
        window = [s for s in states if t0 + start * 1e9 <= s.t_ns <= t0 + end * 1e9]
        assert window, f"no state between {start} and {end} s"
        err = np.abs(window[-1].q[g1.arm_idx] - arm_vector(pose))
        assert err.max() < 0.05, f"pose at {end} s: arm error {np.round(err, 3)}"
    closed = np.array(g1.hand_poses["right_closed"])
    right_hand = g1.hand_idx[7:]
    late = [s for s in states if t0 + 7.5e9 <= s.t_ns <= t0 + 7.95e9][-1]
    assert np.abs(late.q[right_hand] - closed).max() < 0.1

    # The cockpit stopped: the watchdog tripped once, into hold (how soon after the last packet:
    # bench/bench_e2e_timing.py).
    first_hold = next(s for s in states if s.mode == "hold" and s.t_ns > stats["last_send_ns"])
    assert first_hold.counters["watchdog_trips"] == 1

    # SIGTERM: the robot exits, cleanly (how fast: bench/bench_e2e_timing.py).
    robot_proc.terminate_and_time(signal.SIGTERM)
    assert robot_proc.p.returncode == 0


def test_sigterm_stops_cockpit_and_a_second_cockpit_cannot_take_over(live_robot, tmp_path, port):
    robot_proc, rec = live_robot
    script = tmp_path / "long.txt"
    script.write_text("0 vx=0 left_arm=0,0,0,0,0,0,0\n60 left_arm=-0.5,0,0,0.5,0,0,0\n")
    first = cockpit(port, tmp_path / "c1.log", "--input", "script", str(script), "--source-id", "101")
    assert rec.wait_for(lambda s: s.mode == "teleop" and s.lease_holder == 101, timeout=20), first.output()

    second = cockpit(port, tmp_path / "c2.log", "--input", "script", str(script), "--source-id", "202")
    assert second.wait(timeout=20) == 3
    assert "refused the lease" in second.output() and "101" in second.output()
    assert rec.latest().lease_holder == 101

    first.terminate_and_time(signal.SIGTERM)
    assert first.p.returncode == 0
    assert rec.wait_for(lambda s: s.mode == "hold" and s.lease_holder is None, timeout=1.0)
    robot_proc.terminate_and_time(signal.SIGINT)
    assert robot_proc.p.returncode == 0


def test_killed_cockpit_loses_the_lease(live_robot, tmp_path, port):
    robot_proc, rec = live_robot
    script = tmp_path / "long.txt"
    script.write_text("0 vx=0\n60\n")
    c = cockpit(port, tmp_path / "c.log", "--input", "script", str(script), "--source-id", "303")
    assert rec.wait_for(lambda s: s.lease_holder == 303, timeout=20), c.output()
    epoch = rec.latest().lease_epoch
    c.p.kill()  # SIGKILL: no release message, only the liveliness token disappears
    lapsed = rec.wait_for(lambda s: s.lease_holder is None, timeout=2.0)
    assert lapsed is not None and lapsed.lease_epoch == epoch + 1
    assert "lost its liveliness token" in robot_proc.output()
