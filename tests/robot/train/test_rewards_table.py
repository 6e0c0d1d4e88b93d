"""The paper's reward table beyond the tracking terms: each penalty is zero where it should be
and grows with what it penalizes. Foot geometry comes from the real model's sensors."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest
from homie_common.profiles import load_profile
from homie_robot.loco.profile import load_policy_profile
from homie_train_loco.config import RewardConfig, SimConfig
from homie_train_loco.rewards import StepData, terms
from homie_train_loco.sim import body_joints, build_model, layout, soles_world

CFG = RewardConfig()


@pytest.fixture(scope="module")
def g1():
    m = build_model(SimConfig())
    robot, policy = load_profile("g1"), load_policy_profile("homie_g1")
    lay = layout(m, robot, policy)
    names = body_joints(robot)
    default = policy.defaults(names)
    return m, lay, names, default


def soles(g1, **offsets) -> np.ndarray:
    """Sole corners with the robot upright at its default pose plus joint offsets (name: rad)."""
    m, lay, names, default = g1
    d = mujoco.MjData(m)
    d.qpos[2] = 0.8
    q = default.copy()
    for name, dq in offsets.items():
        q[names.index(name)] += dq
    d.qpos[lay.joint_qadr] = q
    mujoco.mj_forward(m, d)
    return soles_world(d.sensordata[None].copy(), lay)


def step(g1, corners: np.ndarray, **fields) -> StepData:
    _, lay, names, default = g1
    j, a = len(names), len(lay.leg_idx)
    z = lambda *shape: np.zeros((1, *shape))
    base = StepData(
        command=np.array([[0.0, 0.0, 0.0, 0.74]]), lin_vel=z(3), ang_vel=z(3), yaw_rate=np.zeros(1),
        gravity=np.array([[0.0, 0.0, -1.0]]), height=np.array([0.74]), q=default[None].copy(), dq=z(j),
        dq_prev=z(j), q_default=default, q_lower=default - 1, q_upper=default + 1, knee_idx=np.array([3, 9]),
        knee_range=(np.full(2, -0.1), np.full(2, 2.9)), hip_idx=np.array([1, 2, 7, 8]), ankle_idx=np.array([5, 11]),
        torque=z(j), torque_demand=z(j), effort=np.full(j, 50.0), leg_idx=lay.leg_idx, q_target=default[None].copy(),
        action_low=np.full(a, -4.0), action_high=np.full(a, 4.0), sole_corners=corners, base_lin_vel=z(3),
        action=z(a), action_prev=z(a), action_prev2=z(a), foot_pos=z(2, 3), foot_vel=z(2, 3),
        foot_force=np.tile([0.0, 0.0, 170.0], (1, 2, 1)), contact=np.ones((1, 2), bool),
        first_contact=np.zeros((1, 2), bool), air_time=z(2), feet_lateral=np.array([0.25]),
        knees_lateral=np.array([0.25]))
    return replace(base, **fields)


def term(data: StepData, name: str) -> float:
    return float(terms(data, CFG)[name][0])


def test_every_new_term_is_a_penalty():
    for name in ("feet_ground_parallel", "feet_parallel", "joint_power", "torque_limits", "joint_tracking",
                 "feet_contact_force", "contact_momentum", "action_vanish"):
        assert CFG.scales[name] < 0, name


def test_flat_parallel_soles_at_the_default_pose(g1):
    s = step(g1, soles(g1))
    assert term(s, "feet_ground_parallel") < 1e-10
    assert term(s, "feet_parallel") < 1e-10


def test_a_rolled_ankle_tilts_its_sole(g1):
    flat = term(step(g1, soles(g1)), "feet_ground_parallel")
    small = term(step(g1, soles(g1, left_ankle_roll_joint=0.1)), "feet_ground_parallel")
    large = term(step(g1, soles(g1, left_ankle_roll_joint=0.25)), "feet_ground_parallel")
    assert flat < small < large


def test_a_turned_hip_splays_the_feet(g1):
    assert term(step(g1, soles(g1, left_hip_yaw_joint=0.3)), "feet_parallel") > 1e-4
    # both feet turned the same way stay parallel to each other
    both = soles(g1, left_hip_yaw_joint=0.3, right_hip_yaw_joint=0.3)
    assert term(step(g1, both), "feet_parallel") < term(step(g1, soles(g1, left_hip_yaw_joint=0.3)), "feet_parallel")


def test_torque_limits_count_only_demand_beyond_the_motor(g1):
    s = step(g1, soles(g1))
    j = s.q.shape[1]
    within = replace(s, torque_demand=np.full((1, j), 40.0))
    beyond = replace(s, torque_demand=np.r_[np.full(j - 1, 40.0), -80.0][None])
    assert term(within, "torque_limits") == 0.0
    assert term(beyond, "torque_limits") == pytest.approx(30.0)


def test_torque_limits_over_the_legs_only_ignore_the_arms_the_curriculum_drives(g1):
    _, lay, names, _ = g1
    s = step(g1, soles(g1))
    j = s.q.shape[1]
    arm, knee = names.index("right_wrist_yaw_joint"), names.index("left_knee_joint")
    assert arm not in lay.leg_idx and knee in lay.leg_idx
    legs_only = replace(CFG, torque_limits_legs_only=True)
    for joint, paper, ours in ((arm, 30.0, 0.0), (knee, 30.0, 30.0)):
        demand = np.full((1, j), 40.0)
        demand[0, joint] = -80.0
        data = replace(s, torque_demand=demand)
        assert term(data, "torque_limits") == pytest.approx(paper)
        assert float(terms(data, legs_only)["torque_limits"][0]) == pytest.approx(ours)


def test_action_vanish_counts_only_actions_past_the_joint_range(g1):
    s = step(g1, soles(g1))
    a = s.action.shape[1]
    assert term(replace(s, action=np.full((1, a), 3.9)), "action_vanish") == 0.0
    over = np.zeros((1, a))
    over[0, 0], over[0, 1] = 5.0, -6.0
    assert term(replace(s, action=over), "action_vanish") == pytest.approx(3.0)


def test_joint_power_is_per_unit_speed_and_never_divides_by_zero(g1):
    s = step(g1, soles(g1))
    j = s.q.shape[1]
    working = replace(s, torque=np.full((1, j), 10.0), dq=np.full((1, j), 1.0))
    still = term(working, "joint_power")
    moving = term(replace(working, base_lin_vel=np.array([[1.0, 0.0, 0.0]])), "joint_power")
    assert np.isfinite(still) and still == pytest.approx(10.0 * j / CFG.power_speed_floor)
    assert moving == pytest.approx(10.0 * j / 1.0)


def test_contact_force_and_momentum(g1):
    s = step(g1, soles(g1))
    assert term(s, "feet_contact_force") == 0.0  # standing: 170 N a foot
    stomp = replace(s, foot_force=np.array([[[0.0, 0.0, 700.0], [0.0, 0.0, 170.0]]]),
                    foot_vel=np.array([[[0.0, 0.0, -0.5], [0.0, 0.0, 0.0]]]))
    assert term(stomp, "feet_contact_force") == pytest.approx(700.0 - CFG.max_contact_force)
    assert term(stomp, "contact_momentum") == pytest.approx(350.0)
    assert term(s, "joint_tracking") == 0.0
