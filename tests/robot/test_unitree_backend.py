"""The real-G1 backend against a message-level fake of unitree_sdk2py with MuJoCo behind it."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from homie_robot.backends import BackendOptions, make_backend
from homie_robot.backends.mujoco_sim import MujocoBackend
from homie_robot.backends.unitree_g1 import SdkMissing, UnitreeG1Backend, load_unitree_sdk
from tests.robot.fake_unitree import Bus, FakeG1
from tests.homie_checkpoint import CKPT, SKIP_REASON


@pytest.fixture
def g1_over_dds(g1):
    bus = Bus()
    robot = FakeG1(bus, MujocoBackend(g1, harness=True))
    backend = UnitreeG1Backend(g1, bus.sdk(), interface="eth0")
    yield bus, robot, backend
    robot.close()


def test_commands_reach_every_motor_in_g1_order_with_crc(g1_over_dds, g1):
    bus, robot, backend = g1_over_dds
    assert bus.domain == (0, "eth0")
    q = g1.default_pose.copy()
    q[g1.arm_idx] = g1.arm_poses["reach"]
    q[g1.hand_idx] = g1.hand_poses["left_closed"] + g1.hand_poses["right_closed"]
    for _ in range(100):
        backend.set_targets(q, g1.kp, g1.kd)
        backend.step(0.02)
    assert robot.bad_crc == 0 and robot.commands == 100
    assert robot.mode_machine_seen == {FakeG1.MODE_MACHINE}  # echoed from the state
    r = backend.read()
    np.testing.assert_allclose(r.q[g1.arm_idx], g1.arm_poses["reach"], atol=0.05)
    np.testing.assert_allclose(r.q[g1.hand_idx], q[g1.hand_idx], atol=0.1)
    assert abs(r.imu_quat[0]) > 0.99 and r.imu_gyro.shape == (3,)


def test_damping_gains_reach_the_motors(g1_over_dds, g1):
    _, robot, backend = g1_over_dds
    backend.set_targets(g1.default_pose, np.zeros_like(g1.kp), g1.kd)
    backend.step(0.02)
    assert not robot.kp.any() and np.array_equal(robot.kd, g1.kd)


def test_no_state_is_a_clear_error(g1):
    with pytest.raises(RuntimeError, match="no rt/lowstate from the G1"):
        UnitreeG1Backend(g1, Bus().sdk(), interface="eth9", state_timeout_s=0.1)


def test_missing_sdk_names_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "unitree_sdk2py", None)
    with pytest.raises(SdkMissing, match="unitree_sdk2_python"):
        load_unitree_sdk()
    with pytest.raises(SdkMissing):
        make_backend("unitree", None, BackendOptions())


@pytest.mark.skipif(not CKPT.is_file(), reason=SKIP_REASON)
def test_homie_policy_walks_through_the_sdk_messages(g1):
    pytest.importorskip("onnxruntime", reason="needs the onnx extra")
    from homie_robot.loco.runner import LocoRunner

    bus = Bus()
    robot = FakeG1(bus, MujocoBackend(g1, harness=False))
    backend = UnitreeG1Backend(g1, bus.sdk())
    runner = LocoRunner.from_checkpoint(CKPT, g1)
    robot.close()  # from here on the robot steps only on commands, so the test is deterministic
    q, kp, kd = g1.default_pose.copy(), g1.kp.copy(), g1.kd.copy()
    vx = []
    for i in range(400):
        legs = runner.step(backend.read(), np.array([0.5 if i > 100 else 0.0, 0, 0, 0.74]))
        q[legs.idx], kp[legs.idx], kd[legs.idx] = legs.q, legs.kp, legs.kd
        backend.set_targets(q, kp, kd)
        backend.step(0.02)
        if i > 250:
            vx.append(robot.base_velocity()[0])
    assert np.mean(vx) > 0.35


def test_lowcmd_at_500_hz_carries_the_targets_given_between(g1):
    """With the controller's hook, one 20 ms period is ten rt/lowcmd, each with the arm
    targets the hook gave just before it (the G1's 500 Hz low-level command)."""
    bus = Bus()
    robot = FakeG1(bus, MujocoBackend(g1, harness=True), step_per_command=0.002)
    backend = UnitreeG1Backend(g1, bus.sdk())
    try:
        assert backend.substeps(0.02) == 10
        q = g1.default_pose.copy()
        backend.set_targets(q, g1.kp, g1.kd)
        given = []

        def between():
            q[g1.arm_idx[3]] += 0.01  # the left elbow, one step of the slew limit at a time
            given.append(q[g1.arm_idx].copy())
            return g1.arm_idx, q[g1.arm_idx]
        backend.step(0.02, between)
        assert robot.commands == 10 and backend.writes == 10 and robot.bad_crc == 0
        np.testing.assert_allclose(robot.arm_targets[1:], given, atol=1e-6)  # each command, the newest targets
        assert robot.arm_targets[-1][3] - robot.arm_targets[0][3] == pytest.approx(0.09, abs=1e-6)
    finally:
        robot.close()
