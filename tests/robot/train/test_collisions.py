"""The Dex3-1 hands and the Menagerie self-collisions in the training model (homie_train_loco/collisions.py).

Checked against the model eval-loco scores on: the same mass, the same centre of mass
of each hand, no contact where the reference has none, a contact where it has one.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from homie_train_loco.collisions import hand_inertias, principal_axes, reference_model
from homie_train_loco.config import SimConfig
from homie_train_loco.sim import build_model

from homie_common.profiles import load_profile


@pytest.fixture(scope="module")
def reference() -> mujoco.MjModel:
    return reference_model()


@pytest.fixture(scope="module")
def full() -> mujoco.MjModel:
    return build_model(SimConfig(dex3_hands=True, self_collisions=True))


@pytest.fixture(scope="module")
def plain() -> mujoco.MjModel:
    return build_model(SimConfig())


def posed(m: mujoco.MjModel, **joints: float) -> mujoco.MjData:
    """The robot profile's default pose, upright in the air, with some joints moved; kinematics only."""
    d = mujoco.MjData(m)
    for j in load_profile("g1").joints:
        if j.group != "hand" or mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j.name) >= 0:
            d.qpos[m.jnt_qposadr[m.joint(j.name).id]] = joints.get(j.name, j.default)
    d.qpos[2], d.qpos[3:7] = 1.0, (1, 0, 0, 0)
    mujoco.mj_forward(m, d)
    return d


def touching(m: mujoco.MjModel, d: mujoco.MjData) -> set[tuple[str, str]]:
    """Body pairs in contact (floor excluded), names sorted."""
    out = set()
    for c in d.contact[:d.ncon]:
        a, b = (m.body(m.geom_bodyid[g]).name for g in (c.geom1, c.geom2))
        if "world" not in (a, b):
            out.add(tuple(sorted((a, b))))
    return out


def test_hands_give_the_training_model_the_reference_mass(plain, full, reference):
    assert plain.body_subtreemass[0] == pytest.approx(reference.body_subtreemass[0] - 2 * 0.5263, abs=1e-3)
    assert full.body_subtreemass[0] == pytest.approx(reference.body_subtreemass[0], rel=1e-9)


def test_each_hand_has_the_reference_hands_centre_of_mass_and_inertia(full, reference):
    """A rigid wrist with the hand folded in moves its centre of mass where the reference's subtree has it."""
    dr, df = posed(reference), posed(full)
    for name in ("left_wrist_yaw_link", "right_wrist_yaw_link"):
        assert np.allclose(df.subtree_com[full.body(name).id], dr.subtree_com[reference.body(name).id], atol=1e-9)
    hand = hand_inertias(reference)[0]
    moments, quat = principal_axes(hand.inertia)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    rot = rot.reshape(3, 3)
    assert np.allclose(rot @ np.diag(moments) @ rot.T, hand.inertia, atol=1e-12)
    assert np.allclose(full.body_inertia[full.body(hand.body).id], moments)


def test_nothing_touches_at_the_default_pose(full, reference):
    assert touching(reference, posed(reference)) == set()
    assert touching(full, posed(full)) == set()


def test_an_arm_swung_into_the_body_touches_it_only_with_self_collisions(full, plain, reference):
    """Shoulder pitched forward and rolled inward, elbow straight: the arm crosses the torso.

    The reference says which bodies touch; the training model must find contacts between
    the same links, and the feet-only model none at all.
    """
    pose = {"left_shoulder_pitch_joint": -1.2, "left_shoulder_roll_joint": -1.4, "left_elbow_joint": 0.0}
    ref_pairs = touching(reference, posed(reference, **pose))
    ref_pairs = {p for p in ref_pairs if "hand_" not in p[0] + p[1]}  # finger links are the wrist's in training
    assert ref_pairs, "the pose must make the reference's arm touch its body"
    assert touching(full, posed(full, **pose)) & ref_pairs
    assert touching(plain, posed(plain, **pose)) == set()


def test_knee_against_knee_collides(full, reference):
    pose = {"left_hip_roll_joint": -0.4, "right_hip_roll_joint": 0.4, "left_knee_joint": 1.0, "right_knee_joint": 1.0,
            "left_hip_pitch_joint": -0.8, "right_hip_pitch_joint": -0.8}
    pairs = touching(full, posed(full, **pose))
    assert touching(reference, posed(reference, **pose)) & pairs
    assert any("knee" in a and "knee" in b for a, b in pairs)


def test_no_pair_joins_a_body_and_its_parent(full):
    for i in range(full.npair):
        a, b = (int(full.geom_bodyid[g]) for g in (full.pair_geom1[i], full.pair_geom2[i]))
        assert full.body_parentid[a] != b and full.body_parentid[b] != a, full.pair(i).name


def test_a_squat_steps_stably_with_self_collisions(full):
    """The training solver (0.005 s Euler, 3 iterations) with the added pairs: no blow-up."""
    d = posed(full, left_knee_joint=1.5, right_knee_joint=1.5, left_hip_pitch_joint=-1.0, right_hip_pitch_joint=-1.0)
    d.qpos[2] = 0.6
    for _ in range(400):
        mujoco.mj_step(full, d)
    assert np.all(np.isfinite(d.qpos)) and np.abs(d.qvel).max() < 50
