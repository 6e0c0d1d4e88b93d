"""The kinematic backend of the scale benchmark: joints close on their targets, damping holds."""

import numpy as np

from homie_robot.backends import BackendOptions, make_backend


def test_joints_follow_targets_and_damping_holds(g1):
    b = make_backend("kinematic", g1, BackendOptions())
    target = g1.default_pose.copy()
    target[g1.arm_idx] += 0.4
    b.set_targets(target, g1.kp, g1.kd)
    for _ in range(50):  # 1 s at 50 Hz, 20 time constants
        b.step(0.02)
    r = b.read()
    np.testing.assert_allclose(r.q, target, atol=1e-6)
    assert abs(r.imu_quat[0]) == 1.0 and r.base_height == g1.standing_pelvis_height
    held = r.q.copy()
    b.set_targets(g1.default_pose, np.zeros_like(g1.kp), g1.kd)  # damping: kp 0
    b.step(0.02)
    np.testing.assert_array_equal(b.read().q, held)
