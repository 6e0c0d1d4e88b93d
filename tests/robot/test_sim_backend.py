"""The MuJoCo G1 backend: PD tracks targets, the harness holds the pelvis, damping goes limp."""

import numpy as np
import pytest

from homie_robot.backends import BackendOptions, make_backend

POSE = np.array([-0.5, 0.3, 0.2, 1.0, 0.3, 0.2, -0.2, 0.4, -0.3, -0.2, 0.8, -0.3, -0.4, 0.3])


@pytest.fixture
def sim(g1):
    b = make_backend("sim", g1, BackendOptions(harness=True))
    yield b
    b.close()


def run(b, seconds, dt=0.02):
    for _ in range(int(seconds / dt)):
        b.step(dt)
    return b.read()


def test_arm_pd_tracks_a_pose_and_harness_holds_pelvis(sim, g1):
    q = g1.default_pose.copy()
    q[g1.arm_idx] = POSE
    sim.set_targets(q, g1.kp, g1.kd)
    r = run(sim, 2.0)
    assert np.abs(r.q[g1.arm_idx] - POSE).max() < 0.05
    assert 0.70 < r.base_height < 0.85
    assert abs(r.imu_quat[0]) > 0.99  # upright
    assert r.sim_time == pytest.approx(2.0, abs=0.003)


def test_damping_lets_a_raised_arm_sink_slowly(sim, g1):
    q = g1.default_pose.copy()
    q[g1.arm_idx] = POSE
    sim.set_targets(q, g1.kp, g1.kd)
    before = run(sim, 1.5)
    sim.set_targets(q, np.zeros_like(g1.kp), g1.kd)
    after = run(sim, 0.5)
    moved = np.abs(after.q[g1.arm_idx] - before.q[g1.arm_idx]).max()
    assert moved > 0.02  # no stiffness: gravity wins
    assert np.abs(after.dq).max() < 20.0  # but damped, not a collapse


def test_unknown_backend_is_a_clear_error(g1):
    with pytest.raises(ValueError, match="unknown robot backend 'real'.*sim"):
        make_backend("real", g1, BackendOptions())


def test_a_target_past_the_joint_range_is_not_clipped_to_it(sim, g1):
    """The G1's motors take any target: past the range the PD force keeps growing with the
    error (to the torque limit), as in homie-train-loco and legged_gym. The Menagerie's
    actuators would clip the target to the range: kp x 0.15 = 45 N m less here."""
    knee = g1.joint_names.index("left_knee_joint")
    target = g1.upper[knee] + 0.15
    q = g1.default_pose.copy()
    q[knee] = target
    sim.set_targets(q, g1.kp, g1.kd)
    r = run(sim, 1.0)
    force = sim.data.actuator_force[sim.robot.act[knee]]
    assert force == pytest.approx(g1.kp[knee] * (target - r.q[knee]) - g1.kd[knee] * r.dq[knee], abs=0.5)
    assert force > g1.kp[knee] * (g1.upper[knee] - r.q[knee]) + 40.0
