"""Target shaping: clamped to limits, at most max_vel * dt per tick."""

import numpy as np

from homie_robot.targets import TargetShaper


def test_jump_is_slew_limited_then_reached(g1):
    sh = TargetShaper(g1, upper_body_max_vel=3.0, hand_max_vel=10.0)
    arm = g1.arm_idx
    sh.set_desired(arm, np.full(14, 1.0))
    first = sh.step(0.02)[arm] - g1.default_pose[arm]
    assert np.all(np.abs(first) <= 3.0 * 0.02 + 1e-12)
    for _ in range(200):
        q = sh.step(0.02)
    expected = np.clip(np.full(14, 1.0), g1.lower[arm], g1.upper[arm])
    np.testing.assert_allclose(q[arm], expected)


def test_desired_outside_limits_is_clamped(g1):
    sh = TargetShaper(g1, 3.0, 10.0)
    sh.set_desired(g1.hand_idx, np.full(14, 100.0))
    np.testing.assert_allclose(sh.desired[g1.hand_idx], g1.upper[g1.hand_idx])


def test_legs_not_touched(g1):
    sh = TargetShaper(g1, 3.0, 10.0)
    legs = g1.indices("leg")
    sh.set_desired(g1.arm_idx, np.full(14, 0.5))
    np.testing.assert_array_equal(sh.step(0.02)[legs], g1.default_pose[legs])
