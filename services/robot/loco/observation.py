"""The HOMIE observation: a history of frames [C_t, ω, g, q - q0, dq, a_{t-1}], oldest first."""

from __future__ import annotations

import numpy as np

from homie_robot.loco.profile import PolicyProfile


def projected_gravity(quat_wxyz: np.ndarray) -> np.ndarray:
    """World gravity direction (0, 0, -1) in the body frame."""
    w, x, y, z = quat_wxyz
    return -np.array([2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)])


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

    def reset(self) -> None:
        self.history[:] = 0.0
        self.last_action[:] = 0.0

    def build(self, command: np.ndarray, gyro: np.ndarray, quat: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        p = self.p
        frame = np.concatenate(
            (
                command * p.command_scale,
                gyro * p.ang_vel_scale,
                projected_gravity(quat) * p.gravity_scale,
                (q[self.idx] - self.q0) * p.dof_pos_scale,
                dq[self.idx] * p.dof_vel_scale,
                self.last_action,
            )
        )
        self.history[:-1] = self.history[1:]  # oldest first: shift left, newest at the end
        self.history[-1] = frame
        return self.history.reshape(1, -1)
