"""Arm inverse kinematics: solutions are checked by forward kinematics in the real model."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from homie_sim.reach import ARM_JOINTS, DEX3_GRIP, hand_frame, solve_arm
from homie_sim.scene import HANDOVER, build_spec


@pytest.fixture(scope="module")
def model(g1):
    return build_spec(g1, HANDOVER, ["g1a", "g1b"]).compile()


def rest_qpos(model) -> np.ndarray:
    data = mujoco.MjData(model)
    return data.qpos.copy()


def grip_and_frame(model, qpos, prefix, side, q):
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    for name, v in zip(ARM_JOINTS, q):
        data.qpos[model.jnt_qposadr[model.joint(f"{prefix}{side}_{name}_joint").id]] = v
    mujoco.mj_kinematics(model, data)
    body = data.body(f"{prefix}{side}_wrist_yaw_link")
    frame = body.xmat.reshape(3, 3)
    return body.xpos + frame @ np.array(DEX3_GRIP[side]), frame


@pytest.mark.parametrize("side", ["left", "right"])
def test_hand_frame_is_a_rotation_with_the_palm_where_asked(side):
    frame = hand_frame((1.0, 1.0, 0.0), (0.0, 0.2, -1.0), side)
    assert np.allclose(frame.T @ frame, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(frame), 1.0)
    assert np.allclose(frame[:, 0], np.array([1.0, 1.0, 0.0]) / np.sqrt(2))
    palm = frame[:, 1] if side == "right" else -frame[:, 1]
    assert palm[2] < -0.9  # facing down, as asked (made orthogonal to the fingers)


def test_hand_frame_refuses_parallel_directions():
    with pytest.raises(ValueError, match="parallel"):
        hand_frame((0.0, 0.0, 1.0), (0.0, 0.0, -2.0), "right")


def test_solution_puts_the_grip_point_on_the_target_with_the_asked_orientation(model):
    qpos = rest_qpos(model)
    apple = np.array(next(p.pos for p in HANDOVER.props if p.name == "apple"))
    yaw = np.radians(-30)
    rot = hand_frame((np.cos(yaw), np.sin(yaw), 0.0), (0.0, 0.0, -1.0), "right")  # palm down, fingers forward-out
    sol = solve_arm(model, qpos, "g1a/", "right", apple, rot)
    point, frame = grip_and_frame(model, qpos, "g1a/", "right", sol.q)
    assert sol.position_error < 1e-3 and np.linalg.norm(point - apple) < 1e-3
    assert sol.angle_error_deg < 1.0
    assert np.degrees(np.arccos(np.clip((np.trace(rot.T @ frame) - 1) / 2, -1, 1))) < 1.0


def test_out_of_reach_reports_the_miss_and_stays_within_the_joint_limits(model):
    qpos = rest_qpos(model)
    far = np.array([1.5, -0.3, 0.9])  # beyond g1b, 2 m from g1a's shoulder
    sol = solve_arm(model, qpos, "g1a/", "right", far)
    joints = [model.joint(f"g1a/right_{j}_joint").id for j in ARM_JOINTS]
    lo, hi = model.jnt_range[joints, 0], model.jnt_range[joints, 1]
    assert np.all(sol.q >= lo - 1e-9) and np.all(sol.q <= hi + 1e-9)
    point, _ = grip_and_frame(model, qpos, "g1a/", "right", sol.q)
    assert sol.position_error > 1.0
    assert np.isclose(sol.position_error, np.linalg.norm(far - point))


def test_the_given_pose_is_left_alone(model):
    qpos = rest_qpos(model)
    before = qpos.copy()
    sol = solve_arm(model, qpos, "g1b/", "left", np.array([0.1, -0.2, 1.0]))
    assert sol.position_error < 0.01
    assert np.array_equal(qpos, before)


def test_bad_side_is_refused(model):
    with pytest.raises(ValueError, match="side"):
        solve_arm(model, rest_qpos(model), "g1a/", "middle", np.zeros(3))
