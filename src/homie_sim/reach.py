"""Arm inverse kinematics on a compiled MuJoCo model: a hand pose in, 7 joint angles out.

Scripts and tests command joint angles, but a task is easier to say as "put this hand
here, palm down". `solve_arm` turns one into the other with damped least squares on the
arm's own joints (the rest of the body stays as the given qpos has it), clipped to the
joint limits at every iteration, so the answer is always a pose the robot can take.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

ARM_JOINTS = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")

# Where a ball sits when a Dex3-1 hand closes on it, in its wrist-yaw link's frame: the
# closing fingertips and thumb meet about 0.12-0.16 m out along x, 0.05-0.07 m to the palm
# side (+y on the right hand, -y on the left). Measured from the finger geoms' positions
# between the profile's open and closed poses.
DEX3_GRIP = {"right": (0.135, 0.06, 0.0), "left": (0.135, -0.06, 0.0)}


@dataclass(frozen=True)
class ArmSolution:
    q: np.ndarray  # 7 joint angles, G1 arm order
    position_error: float  # m, grip point to target
    angle_error_deg: float  # hand frame to target frame (0 when no orientation was asked)


def hand_frame(forward: tuple[float, float, float], palm: tuple[float, float, float], side: str) -> np.ndarray:
    """The wrist frame whose fingers point `forward` and whose palm faces `palm` (world vectors).

    The Dex3-1 palm is the wrist frame's +y on the right hand and -y on the left.
    """
    x = np.asarray(forward, dtype=float)
    x /= np.linalg.norm(x)
    p = np.asarray(palm, dtype=float)
    p = p - x * (p @ x)
    if np.linalg.norm(p) < 1e-9:
        raise ValueError("forward and palm directions must not be parallel")
    p /= np.linalg.norm(p)
    y = p if side == "right" else -p
    return np.column_stack([x, y, np.cross(x, y)])


def solve_arm(model: mujoco.MjModel, qpos: np.ndarray, robot_prefix: str, side: str, target: np.ndarray,
              rotation: np.ndarray | None = None, *, offset: tuple[float, float, float] | None = None,
              q0: np.ndarray | None = None, iterations: int = 300, rotation_weight: float = 0.3) -> ArmSolution:
    """Arm joints that bring the grip point of `side`'s hand to `target` (world), its frame to `rotation`.

    `qpos` is the whole model's pose the rest of the body keeps; `q0` seeds the arm (else
    the arm's angles in `qpos`). `offset` is the grip point in the wrist-yaw frame
    (default: where a Dex3-1 hand holds a ball).
    """
    if side not in ("left", "right"):
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    joints = [model.joint(f"{robot_prefix}{side}_{j}_joint").id for j in ARM_JOINTS]
    qadr = np.array([model.jnt_qposadr[j] for j in joints])
    vadr = np.array([model.jnt_dofadr[j] for j in joints])
    lo, hi = model.jnt_range[joints, 0], model.jnt_range[joints, 1]
    if q0 is not None:
        data.qpos[qadr] = q0
    body = model.body(f"{robot_prefix}{side}_wrist_yaw_link").id
    off = np.asarray(offset if offset is not None else DEX3_GRIP[side], dtype=float)
    target = np.asarray(target, dtype=float)
    jac_p, jac_r = np.zeros((3, model.nv)), np.zeros((3, model.nv))

    def grip() -> tuple[np.ndarray, np.ndarray]:
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        frame = data.xmat[body].reshape(3, 3)
        return data.xpos[body] + frame @ off, frame

    for _ in range(iterations):
        point, frame = grip()
        mujoco.mj_jac(model, data, jac_p, jac_r, point, body)
        err, jac = target - point, jac_p[:, vadr]
        if rotation is not None:
            err = np.concatenate([err, rotation_weight * _rotation_error(frame, rotation)])
            jac = np.vstack([jac, rotation_weight * jac_r[:, vadr]])
        step = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(len(err)), err)
        data.qpos[qadr] = np.clip(data.qpos[qadr] + 0.5 * step, lo, hi)
    point, frame = grip()
    angle = 0.0
    if rotation is not None:
        angle = float(np.degrees(np.arccos(np.clip((np.trace(rotation.T @ frame) - 1.0) / 2.0, -1.0, 1.0))))
    return ArmSolution(data.qpos[qadr].copy(), float(np.linalg.norm(target - point)), angle)


def _rotation_error(frame: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The rotation vector that turns `frame` into `target` (world axes)."""
    q_now, q_want, q_inv, q_err, vel = np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(3)
    mujoco.mju_mat2Quat(q_now, frame.ravel())
    mujoco.mju_mat2Quat(q_want, target.ravel())
    mujoco.mju_negQuat(q_inv, q_now)
    mujoco.mju_mulQuat(q_err, q_want, q_inv)
    mujoco.mju_quat2Vel(vel, q_err, 1.0)
    return vel
