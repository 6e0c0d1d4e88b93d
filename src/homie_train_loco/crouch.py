"""Crouched starting poses for squat commands: an exploration aid, off in the paper's recipe.

Why: started standing, the policy has to stumble into a deep squat before it can learn that
holding one pays. Our run never did: height tracking stayed at 0.78 of its maximum from
2 M to 32 M env steps, although our reward pays HOMIE's own squat better than our policy's
half-bent stand (0.115 vs 0.079 per step at a 0.3 m command). Starting a share of the
episodes as squats, already crouched at the commanded height (reference state
initialisation), shows the value function those states. Alone it was not enough (docs/research-log.md);
with the squat reference (homie_robot/loco/reference.py) the same crouch is also the leg target.

A crouch blends the legs' pitch joints from the default pose (s = 0) toward the deep squat
that HOMIE's checkpoint holds at a 0.28 m command (s = 1), tilts the pelvis so the soles
stay flat, and rests the soles on the floor. `CrouchTable` measures the height of each
blend once with forward kinematics; a reset interpolates it, adds noise, and sets the
pelvis on the floor again with one kinematics pass per crouched env.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .sim import FEET, Layout

# HOMIE's released checkpoint held at zero velocity and a 0.28 m height command (our probe)
DEEP_SQUAT = {"hip_pitch": -2.03, "knee": 2.56, "ankle_pitch": -0.82}
SIDES = ("left", "right")


@dataclass
class CrouchTable:
    """Blends s of the legs' pitch joints with the height command each one meets."""

    joints: np.ndarray  # [3 * 2] indices of hip pitch, knee, ankle pitch of both legs, into the body joints
    q_stand: np.ndarray  # [6] their default angles
    q_deep: np.ndarray  # [6] the deep squat's
    s: np.ndarray  # [K] increasing blends
    height: np.ndarray  # [K] the height command each blend meets (decreasing)

    def pose(self, height: np.ndarray) -> np.ndarray:
        """Leg pitch angles [k, 6] of the crouch nearest each height (the pelvis: sole_pitch, lowest_sole_point)."""
        h = np.clip(height, self.height[-1], self.height[0])
        s = np.interp(-h, -self.height, self.s)  # np.interp needs increasing x
        return self.q_stand + s[:, None] * (self.q_deep - self.q_stand)


def pitch_quat(pitch: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z) [k, 4] of rotations about the y axis (positive: nose down)."""
    half = 0.5 * np.asarray(pitch, dtype=float)
    return np.stack([np.cos(half), np.zeros_like(half), np.sin(half), np.zeros_like(half)], axis=1)


def sole_pitch(q: np.ndarray) -> np.ndarray:
    """Pelvis pitch [k] that levels the soles: hip, knee and ankle pitch [k, 6] sum to the sole's tilt.

    The two legs' sums differ by the noise on their joints; the pelvis splits the difference.
    """
    return -0.5 * (q[:, :3].sum(axis=1) + q[:, 3:].sum(axis=1))


def lowest_sole_point(model: mujoco.MjModel, data: mujoco.MjData, lay: Layout, qpos: np.ndarray) -> float:
    """Height of the lowest sole corner for this qpos (kinematics only: a start must not be in the floor)."""
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    lowest = np.inf
    for name in FEET:
        b = model.body(name).id
        corners = data.xpos[b] + lay.sole_corners @ data.xmat[b].reshape(3, 3).T
        lowest = min(lowest, float(corners[:, 2].min()))
    return lowest


def build_table(model: mujoco.MjModel, lay: Layout, names: list[str], q_default: np.ndarray,
                height_offset: float, samples: int = 41) -> CrouchTable:
    joints = np.array([names.index(f"{side}_{j}_joint") for side in SIDES for j in DEEP_SQUAT])
    q_stand = q_default[joints]
    q_deep = np.array([DEEP_SQUAT[j] for _ in SIDES for j in DEEP_SQUAT])
    s = np.linspace(0.0, 1.0, samples)
    d = mujoco.MjData(model)
    base = d.qpos.copy()
    base[lay.joint_qadr] = q_default
    heights = []
    feet = [model.body(name).id for name in FEET]
    for blend in s:
        q = (q_stand + blend * (q_deep - q_stand))[None, :]
        pitch = float(sole_pitch(q)[0])
        qpos = base.copy()
        qpos[lay.joint_qadr[joints]] = q[0]
        qpos[0:3] = 0.0
        qpos[3:7] = pitch_quat(np.array([pitch]))[0]
        d.qpos[:] = qpos
        mujoco.mj_kinematics(model, d)
        heights.append(-float(d.xpos[feet, 2].mean()) + height_offset)  # pelvis at 0: minus the feet's height
    return CrouchTable(joints, q_stand, q_deep, s, np.array(heights))


def reference_offsets(table: CrouchTable, names: list[str], actions: tuple[str, ...], heights: np.ndarray,
                      walk_height: float) -> np.ndarray:
    """Leg-target offsets [K, A] of the crouch at each height against the one at the walking height.

    What a profile's `[squat_reference]` holds (reference.py); only the pitch joints move.
    """
    q = table.pose(np.asarray(heights, dtype=np.float64))
    q_walk = table.pose(np.array([walk_height]))
    out = np.zeros((len(heights), len(actions)))
    for c, j in enumerate(table.joints):
        out[:, actions.index(names[j])] = q[:, c] - q_walk[0, c]
    return out
