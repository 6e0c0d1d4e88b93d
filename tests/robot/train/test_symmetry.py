"""The mirror map: an involution that swaps left and right with the signs physics demands."""

from __future__ import annotations

import numpy as np
import pytest
from homie_robot.loco.profile import load_policy_profile
from homie_train_loco.symmetry import (
    action_mirror,
    critic_mirror,
    frame_mirror,
    history_mirror,
    joint_mirror,
)


@pytest.fixture(scope="module")
def prof():
    return load_policy_profile("homie_g1")


@pytest.mark.parametrize("make", [frame_mirror, history_mirror, critic_mirror, action_mirror])
def test_mirror_is_an_involution(prof, make):
    m = make(prof)
    x = np.random.default_rng(0).normal(size=(5, len(m.perm)))
    np.testing.assert_array_equal(m(m(x)), x)
    assert sorted(m.perm) == list(range(len(m.perm)))  # a permutation, nothing dropped or doubled


def test_swaps_left_and_right_with_signs(prof):
    m = joint_mirror(prof.joints)
    names = list(prof.joints)
    x = np.arange(1.0, len(names) + 1)
    y = m(x)
    at = lambda n: y[names.index(n)]
    val = lambda n: x[names.index(n)]
    assert at("left_knee_joint") == val("right_knee_joint")
    assert at("right_hip_pitch_joint") == val("left_hip_pitch_joint")
    assert at("left_hip_roll_joint") == -val("right_hip_roll_joint")
    assert at("left_hip_yaw_joint") == -val("right_hip_yaw_joint")
    assert at("right_ankle_roll_joint") == -val("left_ankle_roll_joint")
    assert at("left_ankle_pitch_joint") == val("right_ankle_pitch_joint")
    assert at("waist_yaw_joint") == -val("waist_yaw_joint")
    assert at("left_shoulder_roll_joint") == -val("right_shoulder_roll_joint")
    assert at("left_shoulder_yaw_joint") == -val("right_shoulder_yaw_joint")
    assert at("left_elbow_joint") == val("right_elbow_joint")
    assert at("right_wrist_roll_joint") == -val("left_wrist_roll_joint")
    assert at("right_wrist_yaw_joint") == -val("left_wrist_yaw_joint")
    assert at("left_wrist_pitch_joint") == val("right_wrist_pitch_joint")


def test_mirrored_joint_limits_are_the_partners_limits(prof, g1):
    """Physics check against the robot's own limits: a mirrored pose is a reachable pose.

    left_hip_roll [-0.52, 2.97] must map onto right_hip_roll [-2.97, 0.52] under the sign.
    """
    idx = [g1.joint_names.index(n) for n in prof.joints]
    lo, hi = g1.lower[idx], g1.upper[idx]
    m = joint_mirror(prof.joints)
    box = np.stack([lo, hi])
    mirrored = np.sort(m(box), axis=0)
    np.testing.assert_allclose(mirrored, box, atol=1e-4)


def test_frame_mirror_flips_commands_and_base_motion(prof):
    m = frame_mirror(prof)
    f = np.zeros(prof.frame_size)
    f[:10] = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]  # command (4), ang vel (3), gravity (3)
    np.testing.assert_array_equal(m(f)[:10], [1, -2, -3, 4, -5, 6, -7, 8, -9, 10])


def test_history_mirror_mirrors_every_frame_in_place(prof):
    h, fm = history_mirror(prof), frame_mirror(prof)
    x = np.random.default_rng(1).normal(size=(prof.history, prof.frame_size))
    np.testing.assert_array_equal(h(x.reshape(-1)).reshape(x.shape), fm(x))
