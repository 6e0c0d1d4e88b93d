"""The whole homie stack on the G1's own protocol: real processes, real DDS on loopback.

cockpit --Zenoh--> `homie-robot --backend unitree` --rt/lowcmd (DDS)--> `homie-robot --sim --dds`
                                                   <--rt/lowstate (DDS)--

and an independent client written only with Unitree's Python SDK against the simulator.
"""

from __future__ import annotations

import json
import random
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from homie_robot.loco.shipped import shipped_policy
from tests.e2e.procs import ARM_JOINTS, Proc, StateRecorder, cockpit, console_script
from tests.timing import scaled
from tests.g1dds import NEEDS_SDK

pytestmark = pytest.mark.e2e
pytest.importorskip("unitree_sdk2py", reason=NEEDS_SDK)

LEFT_ARM = [-0.5, 0.3, 0.2, 1.0, 0.3, 0.2, -0.2]
ARM_POSE = "left_arm=" + ",".join(map(str, LEFT_ARM))
CLIENT = Path(__file__).with_name("sdk_client.py")


def dds_sim(domain: int, tmp: Path, *extra: str) -> Proc:
    return Proc([console_script("homie-robot"), "--sim", "--dds", "--dds-interface", "lo", "--dds-domain", str(domain),
                 "--dds-json", str(tmp / "sim.json"), *extra], tmp / "sim.log")


def unitree_robot(domain: int, port: int, tmp: Path) -> Proc:
    return Proc([console_script("homie-robot"), "--backend", "unitree", "--dds-interface", "lo",
                 "--dds-domain", str(domain), "--lowstate-timeout", f"{scaled(30):g}", "--policy", str(shipped_policy()),
                 "--listen", f"tcp/127.0.0.1:{port}"], tmp / "robot.log")


def stop_sim(sim: Proc, tmp: Path) -> dict:
    sim.p.send_signal(signal.SIGINT)
    assert sim.wait(20) == 0, sim.output()
    return json.loads((tmp / "sim.json").read_text())


def test_cockpit_drives_the_unitree_backend_which_drives_the_dds_simulator(tmp_path, port):
    domain = random.randint(1, 232)
    sim = dds_sim(domain, tmp_path)
    robot = unitree_robot(domain, port, tmp_path)
    rec = StateRecorder(port)
    try:
        rec.wait_ready(robot, timeout=60)
        pose = rec.arm_pose()
        right = pose.split()[1]
        script = tmp_path / "drive.txt"
        script.write_text(f"0 {pose} height=0.74 vx=0\n2 {pose}\n4 {ARM_POSE} {right}\n5 vx=0\n5.5 vx=1.0\n"
                          f"11 vx=1.0\n11.5 vx=0\n40\n")
        c = cockpit(port, tmp_path / "cockpit.log", "--input", "script", str(script))
        assert rec.wait_for(lambda s: s.mode == "teleop", timeout=30), f"{c.output()}\n{robot.output()}"
        time.sleep(14.0)  # the arms moved, the robot walked 5.5 s and stopped (script time, wall clock)
        left = [rec.joint_names.index(n) for n in ARM_JOINTS["left"]]
        recent = rec.snapshot()[-25:]
        assert all(s.mode == "teleop" for s in recent), recent[-1].reason
        err = max(np.abs(np.asarray(s.q)[left] - LEFT_ARM).max() for s in recent)
        assert err < 0.05, f"left arm off its command by {err:.3f} rad"
        c.p.send_signal(signal.SIGKILL)  # the link to the operator is cut
        held = rec.wait_for(lambda s: s.mode == "hold", timeout=5)
        assert held is not None and "no valid command" in held.reason, rec.latest()
        time.sleep(1.0)
        summary = stop_sim(sim, tmp_path)
    finally:
        rec.close()
        robot.stop()
        sim.stop()
    assert summary["bad_crc"] == 0 and summary["commands"] > 1000
    assert not summary["hanging"]
    track = np.asarray(summary["pelvis_track"])
    walked = track[-1, 1] - track[0, 1]
    assert walked > 1.0, f"the pelvis went {walked:.2f} m forward"  # π_loco walked, on rt/lowcmd
    assert summary["pelvis_lowest_free"] > 0.6  # and never fell, also after the link was cut


def test_silent_lowstate_makes_the_robot_damp_and_stay_damped(tmp_path, port):
    domain = random.randint(1, 232)
    sim = dds_sim(domain, tmp_path, "--harness")
    robot = unitree_robot(domain, port, tmp_path)
    rec = StateRecorder(port)
    try:
        rec.wait_ready(robot, timeout=60)
        sim.p.send_signal(signal.SIGSTOP)  # the robot's state stops coming; its commands go nowhere
        damped = rec.wait_for(lambda s: s.mode == "damping", timeout=5)
        assert damped is not None and "backend watchdog" in damped.reason, rec.latest()
        sim.p.send_signal(signal.SIGCONT)
        time.sleep(scaled(1.0))
        assert rec.latest().mode == "damping"  # latched: only the holder's engage leaves it
        summary = stop_sim(sim, tmp_path)
    finally:
        sim.p.send_signal(signal.SIGCONT)
        rec.close()
        robot.stop()
        sim.stop()
    assert summary["bad_crc"] == 0


def test_an_independent_sdk_client_reads_state_and_moves_a_joint(tmp_path):
    domain = random.randint(1, 232)
    sim = dds_sim(domain, tmp_path, "--harness")
    try:
        client = Proc([sys.executable, str(CLIENT), str(domain), "lo", "3", "15", "-1.0"], tmp_path / "client.log")
        assert client.wait(60) == 0, f"{client.output()}\n{sim.output()}"
        out = json.loads(client.output().strip().splitlines()[-1])
        summary = stop_sim(sim, tmp_path)
    finally:
        sim.stop()
    assert out["mode_machine"] == 5 and out["lowstate_hz"] > 0
    assert abs(out["last_q"] - -1.0) < 0.1 < abs(out["first_q"] - -1.0), out  # motor 15: left shoulder pitch
    assert summary["commands"] > 100 and summary["bad_crc"] == 0
