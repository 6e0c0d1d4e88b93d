"""A robot without physics: each joint moves toward its PD target, nothing else happens.

For what the network does, not the robot: a scale benchmark runs many robot services on
one machine, and MuJoCo's 500 physics steps a second each would measure the CPU, not the
routers and links (`bench/bench_fleet_scale.py`). Every joint closes on its target with
the time constant `tau_s` (never past it); the pelvis stays upright, still, at standing
height; a joint with kp 0 (damping) stays where it is. Never a stand-in for the
simulator's safety behaviour: no gravity, no fall, no contact.
"""

from __future__ import annotations

import numpy as np

from homie_common.profiles import RobotProfile
from homie_robot.backends import BackendReading


class KinematicBackend:
    def __init__(self, profile: RobotProfile, tau_s: float = 0.05) -> None:
        self.profile, self.tau_s = profile, tau_s
        self.q = profile.default_pose.astype(float).copy()
        self.dq = np.zeros_like(self.q)
        self._target, self._kp = self.q.copy(), profile.kp.astype(float).copy()
        self.t = 0.0

    def set_targets(self, q_target: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> None:
        self._target, self._kp = np.asarray(q_target, float).copy(), np.asarray(kp, float)

    def step(self, dt: float) -> None:
        driven = self._kp > 0
        step = (self._target - self.q) * min(1.0, dt / self.tau_s)
        new = np.where(driven, self.q + step, self.q)
        self.dq = (new - self.q) / dt
        self.q, self.t = new, self.t + dt

    def read(self) -> BackendReading:
        return BackendReading(q=self.q.copy(), dq=self.dq.copy(), imu_quat=np.array([1.0, 0.0, 0.0, 0.0]),
                              imu_gyro=np.zeros(3), base_height=self.profile.standing_pelvis_height, sim_time=self.t,
                              pelvis_above_feet=self.profile.standing_pelvis_height)

    def close(self) -> None:
        pass
