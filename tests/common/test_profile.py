"""The G1 profile agrees with the MuJoCo Menagerie model and docs/locomotion.md."""

import dataclasses

import mujoco
import numpy as np
import pytest

from homie_sim.assets import model_path


def test_limits_match_menagerie_model(g1):
    m = mujoco.MjModel.from_xml_path(str(model_path(g1)))
    for j in g1.joints:
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j.name)
        assert jid >= 0, j.name
        assert (j.lower, j.upper) == pytest.approx(tuple(m.jnt_range[jid]), abs=1e-5), j.name
        assert j.effort == pytest.approx(m.jnt_actfrcrange[jid][1], abs=1e-5), j.name


def test_order_and_groups(g1):
    names = g1.joint_names
    assert len(names) == 43 and len(g1.indices("leg")) == 12 and len(g1.indices("waist")) == 3
    assert names[:6] == [f"left_{n}_joint" for n in ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")]
    assert names[12:15] == ["waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint"]
    assert [names[i] for i in g1.arm_idx[:7]] == [
        f"left_{n}_joint"
        for n in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")
    ]
    assert [names[i] for i in g1.hand_idx[7:]] == [
        f"right_hand_{n}_joint" for n in ("thumb_0", "thumb_1", "thumb_2", "middle_0", "middle_1", "index_0", "index_1")
    ]


def test_leg_gains_and_default_pose_from_loco_md(g1):
    legs = g1.indices("leg")
    np.testing.assert_array_equal(g1.kp[legs[:6]], [150, 150, 150, 300, 40, 40])
    np.testing.assert_array_equal(g1.kd[legs[:6]], [2, 2, 2, 4, 2, 2])
    np.testing.assert_array_equal(g1.default_pose[legs], [-0.1, 0, 0, 0.3, -0.2, 0] * 2)
    assert not g1.default_pose[12:].any()


def test_hand_wire_encoding_round_trips_within_resolution(g1):
    rng = np.random.default_rng(0)
    lo, hi = g1.lower[g1.hand_idx], g1.upper[g1.hand_idx]
    q = lo + (hi - lo) * rng.random(14)
    back = g1.hands_from_wire(g1.hands_to_wire(q))
    np.testing.assert_allclose(back, q, atol=(hi - lo).max() / 65535)
    assert g1.hands_to_wire(lo - 1) == (0,) * 14 and g1.hands_to_wire(hi + 1) == (65535,) * 14


def test_validate_names_the_problem(g1):
    bad = dataclasses.replace(g1, joints=g1.joints[:-1])
    with pytest.raises(ValueError, match="14 hand joints"):
        bad.validate()
    j = dataclasses.replace(g1.joints[0], default=9.0)
    with pytest.raises(ValueError, match="left_hip_pitch_joint default"):
        dataclasses.replace(g1, joints=(j,) + g1.joints[1:]).validate()


def test_unknown_profile_name(tmp_path):
    from homie_common.profiles import load_profile

    with pytest.raises(ValueError, match="no robot profile named 'h1'"):
        load_profile("h1")
