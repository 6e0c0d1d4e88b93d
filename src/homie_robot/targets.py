"""Joint targets the robot actually sends to its PD: clamped, then slew-rate limited.

Whatever the command stream does (a jump, a glitch, a new operator), a target moves at
most `max_vel * dt` per control tick, so the arm never jerks.
"""

from __future__ import annotations

import numpy as np

from homie_common.profiles import RobotProfile


class TargetShaper:
    def __init__(self, profile: RobotProfile, upper_body_max_vel: float, hand_max_vel: float) -> None:
        self.profile = profile
        self.current = profile.default_pose.copy()
        self.desired = profile.default_pose.copy()
        self.max_vel = np.zeros(len(profile.joints))
        self.max_vel[profile.indices("arm")] = upper_body_max_vel
        self.max_vel[profile.indices("waist")] = upper_body_max_vel
        self.max_vel[profile.indices("hand")] = hand_max_vel
        self.max_vel[profile.indices("leg")] = np.inf  # legs belong to the leg controller

    def set_desired(self, idx: np.ndarray | int, values: np.ndarray | float) -> None:
        self.desired[idx] = np.clip(values, self.profile.lower[idx], self.profile.upper[idx])

    def step(self, dt: float) -> np.ndarray:
        limit = self.max_vel * dt
        self.current += np.clip(self.desired - self.current, -limit, limit)
        return self.current
