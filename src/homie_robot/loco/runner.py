"""π_loco in the control loop: reading + C_t -> leg targets and gains, once per 50 Hz tick."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from homie_common.profiles import RobotProfile
from homie_robot.backends import BackendReading
from homie_robot.loco.observation import ObservationBuilder
from homie_robot.loco.policies import LocoPolicy, load_policy
from homie_robot.loco.profile import PolicyProfile, profile_for_checkpoint


@dataclass
class LegCommand:
    idx: np.ndarray  # robot joint indices the policy drives (then the held ones)
    q: np.ndarray
    kp: np.ndarray
    kd: np.ndarray


class LocoRunner:
    def __init__(self, policy: LocoPolicy, profile: PolicyProfile, robot: RobotProfile) -> None:
        self.policy = policy
        self.profile = profile
        names = robot.joint_names
        self.obs = ObservationBuilder(profile, names)
        act = [names.index(n) for n in profile.actions]
        held = [names.index(n) for n in profile.held]
        self._idx = np.array(act + held)
        self._n_act = len(act)
        self._act_default = profile.defaults(profile.actions)
        self._held_q = np.array(list(profile.held.values()))
        held_kp = robot.kp[held] if held else np.zeros(0)
        held_kd = robot.kd[held] if held else np.zeros(0)
        self._kp = np.concatenate([profile.kp, held_kp])
        self._kd = np.concatenate([profile.kd, held_kd])
        self.last_raw = np.zeros(self._n_act, dtype=np.float32)
        self.bad_outputs = 0  # steps whose action was not finite: the last finite one was held instead
        self.reference = profile.squat_reference
        self.reference_height = self.reference.top if self.reference else 0.0

    @classmethod
    def from_checkpoint(cls, path: str | Path, robot: RobotProfile, profile: str | None = None,
                        allow_code: bool = False) -> "LocoRunner":
        """`allow_code`: TorchScript too, which runs the file's own code (policies.py)."""
        path = Path(path)
        prof = profile_for_checkpoint(path, profile)
        return cls(load_policy(path, prof, allow_code), prof, robot)

    def reset(self) -> None:
        self.obs.reset()
        self.last_raw[:] = 0.0
        if self.reference:
            self.reference_height = self.reference.top

    def step(self, r: BackendReading, command: np.ndarray) -> LegCommand:
        """One policy step: `command` is C_t = [vx, vy, yaw_rate, height]."""
        obs = self.obs.build(command, r.imu_gyro, r.imu_quat, r.q, r.dq)
        raw = np.asarray(self.policy(obs), dtype=np.float32)
        if raw.shape != self.last_raw.shape or not np.isfinite(raw).all():
            # A NaN in a target reaches the motors (MuJoCo's controls, the G1's lowcmd) as
            # nonsense: hold the last finite action and count it instead.
            self.bad_outputs += 1
            raw = self.last_raw.copy()
        raw = np.clip(raw, -self.profile.action_clip, self.profile.action_clip)
        self.obs.last_action[:] = raw
        self.last_raw = raw
        legs = self._act_default + self.profile.action_scale * raw
        if self.reference:
            self.reference_height = float(self.reference.follow(np.array(self.reference_height), np.array(command[3])))
            legs = legs + self.reference.offset(np.array([self.reference_height]))[0]
        q = np.concatenate([legs, self._held_q])
        return LegCommand(self._idx, q, self._kp, self._kd)

    def height(self, r: BackendReading) -> float:
        """The policy's notion of torso height (what the height command asks for)."""
        return r.pelvis_above_feet + self.profile.height_offset
