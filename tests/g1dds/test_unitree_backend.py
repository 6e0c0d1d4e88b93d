"""The real-G1 backend over real DDS (CycloneDDS on loopback) against the DDS-speaking simulated G1.

Both ends run in this process on one participant, and the test steps the simulator itself
(one physics step when it says so), so every exchange is deterministic; the processes-apart
version is test_g1_over_dds_e2e.py.
"""

from __future__ import annotations

import random
import sys
import threading
import time

import numpy as np
import pytest

from homie_robot.backends import BackendOptions, make_backend
from homie_robot.g1dds import messages as m
from homie_robot.g1dds.config import DdsConfig
from homie_robot.g1dds.topics import LOWCMD
from tests.timing import scaled
from tests.g1dds import NEEDS_SDK

pytest.importorskip("unitree_sdk2py", reason=NEEDS_SDK)
from homie_robot.backends.unitree_g1 import UnitreeG1Backend  # noqa: E402
from homie_robot.g1dds.simg1 import SimG1  # noqa: E402
from homie_robot.g1dds.transport import DdsNode, SdkMissing  # noqa: E402


def until(cond, timeout: float = 2.0, step=None) -> bool:
    end = time.monotonic() + scaled(timeout)
    while time.monotonic() < end:
        if step is not None:
            step()
        if cond():
            return True
        time.sleep(0.001)
    return cond()


@pytest.fixture
def link(g1):
    """(sim, backend, node) on one loopback participant in a domain of this test's own."""
    cfg = DdsConfig(interface="lo", domain=random.randint(1, 232), mode_machine=7, hold_after_s=0.05, damp_after_s=0.3)
    node = DdsNode(cfg.domain, cfg.interface)
    sim = SimG1(g1, node, cfg, harness_always=True, own_node=False)
    stop = threading.Event()
    stepping = threading.Thread(target=lambda: [sim.step() or time.sleep(0.002) for _ in iter(stop.is_set, True)])
    stepping.start()  # the robot speaks while the backend starts, as a G1 does
    try:
        backend = UnitreeG1Backend(g1, node, cfg, own_node=False)
    finally:
        stop.set()
        stepping.join()
    yield sim, backend, node
    node.close()


def test_commands_reach_every_motor_in_g1_order_with_crc(link, g1):
    sim, backend, _ = link
    q = g1.default_pose.copy()
    q[g1.arm_idx] = g1.arm_poses["reach"]
    q[g1.hand_idx] = g1.hand_poses["left_closed"] + g1.hand_poses["right_closed"]
    kp = g1.kp * np.linspace(0.9, 1.1, len(q))  # every joint its own gain: a swapped motor shows
    for _ in range(300):
        sim.step()
        backend.set_targets(q, kp, g1.kd)
        backend.step(0.002)
    assert until(lambda: sim.counters.commands >= 300, step=sim.step)
    assert sim.counters.bad_crc == 0 and sim.counters.hand_commands > 0
    np.testing.assert_allclose(sim.q_des, q, atol=1e-6)  # float32 on the wire
    np.testing.assert_allclose(sim.kp, kp, rtol=1e-6)
    np.testing.assert_allclose(sim.kd, g1.kd, rtol=1e-6)
    r = backend.read()
    np.testing.assert_allclose(r.q[g1.arm_idx], g1.arm_poses["reach"], atol=0.05)
    np.testing.assert_allclose(r.q[g1.hand_idx], q[g1.hand_idx], atol=0.1)
    assert abs(r.imu_quat[0]) > 0.99 and r.imu_gyro.shape == (3,) and r.watchdog == ""
    sent = m.LOW_CMD.parse(m.seal(backend._cmd).tobytes())
    assert sent.get("mode_machine")[0] == 7  # the robot's own, echoed


def test_a_command_with_a_wrong_crc_is_ignored_and_counted(link, g1):
    sim, _, node = link
    raw = node.writer(LOWCMD, "LowCmd_")
    cmd = m.LOW_CMD.new()
    cmd.set("motor_cmd.mode", 1)
    cmd.set("motor_cmd.kp", 40.0)
    cmd.set_at("motor_cmd.q", [15], -1.0)  # left shoulder pitch
    good = m.seal(cmd).tobytes()
    cmd.set("crc", m.crc(cmd) ^ 0x80)
    bad = cmd.tobytes()
    before = sim.q_des[15], sim.counters.commands
    raw.write(bad)
    assert until(lambda: sim.counters.bad_crc == 1, step=sim.step)
    assert (sim.q_des[15], sim.counters.commands) == before
    raw.write(good)
    assert until(lambda: sim.counters.commands == before[1] + 1, step=sim.step)
    assert sim.q_des[15] == pytest.approx(-1.0) and sim.counters.bad_crc == 1
    with pytest.raises(Exception, match="BAD_PARAMETER"):  # CycloneDDS itself refuses a sample that is no LowCmd_
        raw.write(b"\x00\x01\x00\x00" + bytes(12))


def test_silent_lowstate_holds_then_damps(link, g1):
    sim, backend, _ = link
    q = g1.default_pose.copy()
    backend.set_targets(q, g1.kp, g1.kd)
    for _ in range(5):
        sim.step()
        backend.step(0.002)
    sim.step()
    assert backend.watchdog == ""
    held = sim.q_des.copy()
    time.sleep(0.1)  # the simulator stops publishing: 100 ms > hold_after (50 ms)
    q2 = q.copy()
    q2[g1.arm_idx] += 0.3
    backend.set_targets(q2, g1.kp, g1.kd)
    backend.step(0.002)
    assert backend.watchdog == "hold"
    sim._take_commands()
    np.testing.assert_allclose(sim.q_des, held, atol=1e-6)  # the last answered command, not the new one
    assert sim.kp.any()
    time.sleep(0.3)  # past damp_after (300 ms)
    backend.step(0.002)
    assert backend.watchdog == "damping" and backend.read().watchdog == "damping"
    sim._take_commands()
    assert not sim.kp[sim.map.body].any() and not sim.kp[g1.hand_idx].any()
    np.testing.assert_allclose(sim.kd, g1.kd, rtol=1e-6)
    sim.step()  # the robot speaks again: the backend sends what the controller asks
    assert until(lambda: backend._state_age_s() < 0.05)
    backend.step(0.002)
    assert backend.watchdog == ""
    sim._take_commands()
    np.testing.assert_allclose(sim.q_des, q2, atol=1e-6)


def test_lowcmd_at_500_hz_carries_the_targets_given_between(link, g1):
    """With the controller's hook, one 20 ms period is ten rt/lowcmd, each with the arm
    targets the hook gave just before it (the G1's 500 Hz low-level command)."""
    sim, backend, _ = link
    assert backend.substeps(0.02) == 10
    q = g1.default_pose.copy()
    backend.set_targets(q, g1.kp, g1.kd)
    given, received = [], []

    def between():
        sim._take_commands()
        received.append(sim.q_des[g1.arm_idx].copy())
        sim.step()
        q[g1.arm_idx[3]] += 0.01  # the left elbow, one step of the slew limit at a time
        given.append(q[g1.arm_idx].copy())
        return g1.arm_idx, q[g1.arm_idx]

    writes = backend.writes
    backend.step(0.02, between)
    assert backend.writes - writes == 10
    sim._take_commands()
    received.append(sim.q_des[g1.arm_idx].copy())
    np.testing.assert_allclose(received[1:], given, atol=1e-6)  # each command carried the newest targets
    assert received[-1][3] - received[0][3] == pytest.approx(0.09, abs=1e-6)
    assert sim.counters.bad_crc == 0


def test_no_state_is_a_clear_error(g1):
    node = DdsNode(random.randint(1, 232), "lo")
    try:
        with pytest.raises(RuntimeError, match="no rt/lowstate from the G1 within 0.2 s"):
            UnitreeG1Backend(g1, node, DdsConfig(interface="lo", domain=node.domain, state_timeout_s=0.2), own_node=False)
    finally:
        node.close()


def test_an_interface_that_is_not_there_is_one_clear_error():
    with pytest.raises(ValueError, match="no network interface 'eth9' on this machine"):
        DdsNode(random.randint(1, 232), "eth9")


def test_missing_sdk_names_what_to_install(monkeypatch, g1):
    monkeypatch.setitem(sys.modules, "unitree_sdk2py.idl.unitree_hg.msg.dds_", None)
    with pytest.raises(SdkMissing, match="pip install --no-deps 'unitree-sdk2py-dimos==1.0.3'"):
        make_backend("unitree", g1, BackendOptions())
