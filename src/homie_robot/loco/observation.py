"""The HOMIE observation: a history of frames [C_t, ω, g, q - q0, dq, a_{t-1}], oldest first.

A profile with a gait clock (`gait_period_s`) ends each frame with sin and cos of the gait
phase: the policy steps since its reset, at 50 Hz, over the period. It gives the policy a
rhythm to step to whatever the command, which is what a turn on the spot or a crawl needs.
"""

from __future__ import annotations

import numpy as np

from homie_robot.loco.profile import PolicyProfile

POLICY_DT = 0.02  # s, one π_loco step (50 Hz), in the trainer and the control loop alike


def gait_phase(p: PolicyProfile, steps: np.ndarray | int) -> np.ndarray:
    """Where in its stride the clock is after `steps` policy steps, in [0, 1)."""
    return np.mod(np.asarray(steps, dtype=np.float64) * POLICY_DT / p.gait_period_s, 1.0)


def projected_gravity(quat_wxyz: np.ndarray) -> np.ndarray:
    """World gravity direction (0, 0, -1) in the body frame; quaternions [..., 4] give [..., 3]."""
    w, x, y, z = (quat_wxyz[..., i] for i in range(4))
    return -np.stack([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)], axis=-1)


def build_frame(p: PolicyProfile, command: np.ndarray, gyro: np.ndarray, gravity: np.ndarray, q_rel: np.ndarray,
                dq: np.ndarray, last_action: np.ndarray, steps: np.ndarray | int = 0) -> np.ndarray:
    """One observation frame, scaled as the profile says; every argument may carry leading batch axes.

    Shared by the runner (one robot) and the trainer (a batch), so both see the same layout.
    `q_rel` is q - default and `dq` the joint velocities, both in the profile's joint order;
    `steps` (policy steps since the reset) sets the gait clock where the profile has one.
    """
    parts = [command * p.command_scale, gyro * p.ang_vel_scale, gravity * p.gravity_scale, q_rel * p.dof_pos_scale,
             dq * p.dof_vel_scale, last_action]
    if p.gait_period_s > 0:
        angle = 2.0 * np.pi * gait_phase(p, steps)
        shape = np.shape(command)[:-1]
        parts.append(np.stack([np.broadcast_to(np.sin(angle), shape), np.broadcast_to(np.cos(angle), shape)], axis=-1))
    return np.concatenate(parts, axis=-1)


class ObservationBuilder:
    """Keeps the frame history; `build` appends the newest frame and returns the flat input."""

    def __init__(self, profile: PolicyProfile, robot_joint_names: list[str]) -> None:
        self.p = profile
        missing = [n for n in profile.joints if n not in robot_joint_names]
        if missing:
            raise ValueError(f"policy {profile.name} needs joints the robot lacks: {', '.join(missing)}")
        self.idx = np.array([robot_joint_names.index(n) for n in profile.joints])
        self.q0 = profile.defaults(profile.joints)
        self.history = np.zeros((profile.history, profile.frame_size), dtype=np.float32)
        self.last_action = np.zeros(len(profile.actions), dtype=np.float32)
        self.steps = 0  # frames built since the reset: the gait clock's count

    def reset(self) -> None:
        self.history[:] = 0.0
        self.last_action[:] = 0.0
        self.steps = 0

    def build(self, command: np.ndarray, gyro: np.ndarray, quat: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        frame = build_frame(self.p, command, gyro, projected_gravity(quat), q[self.idx] - self.q0, dq[self.idx],
                            self.last_action, self.steps)
        self.steps += 1
        self.history[:-1] = self.history[1:]  # oldest first: shift left, newest at the end
        self.history[-1] = frame
        return self.history.reshape(1, -1)
