"""Domain randomization terms that MuJoCo has no direct knob for: restitution and torque offsets.

Each is checked against the physics it stands for: a contact's bounce, an actuator's force.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest
from homie_train_loco.config import RandomizationConfig, SimConfig
from homie_train_loco.sim import contact_solref, damping_ratio


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    from homie_train_loco.sim import build_model

    return build_model(SimConfig())


@pytest.mark.parametrize("e", [0.05, 0.2, 0.5, 0.8])
def test_damping_ratio_gives_back_the_restitution_of_a_damped_spring(e):
    zeta = float(damping_ratio(np.array(e)))
    assert 0 < zeta < 1
    assert np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2)) == pytest.approx(e, rel=1e-9)


def test_no_restitution_is_critical_damping_and_more_is_less_damping():
    e = np.linspace(0.0, 1.0, 21)
    z = damping_ratio(e)
    assert z[0] == 1.0
    assert np.all(np.diff(z[e <= 0.9]) < 0)
    assert np.all(z[e >= 0.9] == z[e >= 0.9][0]) and z[-1] > 0  # capped: an undamped contact never settles


def test_direct_solref_at_critical_damping_is_the_default_contact(model):
    """The negative (stiffness, damping) form with ζ = 1 must step exactly like (0.02, 1)."""

    def drop(m: mujoco.MjModel) -> np.ndarray:
        d = mujoco.MjData(m)
        d.qpos[2] = 0.85
        zs = []
        for _ in range(300):
            mujoco.mj_step(m, d)
            zs.append(d.qpos[2])
        return np.array(zs)

    direct = copy.copy(model)
    for pair in range(direct.npair):
        direct.pair_solref[pair] = contact_solref(model, pair, 1.0)
    assert np.allclose(drop(model), drop(direct), atol=1e-9)


def test_less_damping_bounces_higher(model):
    """A foot dropped on the floor rebounds more with a higher restitution."""

    def rebound(zeta: float) -> float:
        m = copy.copy(model)
        for pair in range(m.npair):
            m.pair_solref[pair] = contact_solref(model, pair, zeta)
        m.opt.gravity[:] = 0
        d = mujoco.MjData(m)
        d.qpos[2] = 0.80
        d.qvel[2] = -1.0  # the whole robot falls onto its feet at 1 m/s
        up = 0.0
        for _ in range(200):
            mujoco.mj_step(m, d)
            up = max(up, d.qvel[2])
        return up

    stiff, bouncy = rebound(1.0), rebound(float(damping_ratio(np.array(0.5))))
    assert bouncy > stiff + 0.1, (stiff, bouncy)


def test_torque_offset_adds_a_constant_to_the_actuator_force(model):
    from homie_common.profiles import load_profile
    from homie_robot.loco.profile import load_policy_profile
    from homie_train_loco.sim import ModelPool, layout

    lay = layout(model, load_profile("g1"), load_policy_profile("homie_g1"))
    kp, kd = np.full(len(lay.act), 100.0), np.full(len(lay.act), 2.0)
    cfg = RandomizationConfig(pool=2, torque_offset=0.05)
    pool = ModelPool(model, lay, kp, kd, cfg, np.random.default_rng(3))
    offsets = pool.params["torque_offset"]
    assert offsets.shape == (2, len(lay.act)) and np.all(np.abs(offsets) <= 0.05) and np.any(offsets != 0)
    m = pool.models[1]
    d = mujoco.MjData(m)
    d.ctrl[lay.act] = 0.1
    mujoco.mj_forward(m, d)
    q, dq = d.qpos[m.jnt_qposadr[m.actuator_trnid[lay.act, 0]]], d.qvel[m.jnt_dofadr[m.actuator_trnid[lay.act, 0]]]
    pd = m.actuator_gainprm[lay.act, 0] * 0.1 - m.actuator_gainprm[lay.act, 0] * q + m.actuator_biasprm[lay.act, 2] * dq
    assert np.allclose(d.actuator_force[lay.act] - pd, offsets[1], atol=1e-9)
