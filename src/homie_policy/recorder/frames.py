"""One dataset frame from one snapshot: what the robot measured, and what it was told.

observation.state: the upper body the operator drives (arms, hands, waist yaw), measured.
action: what the holder's packet commanded for the same joints plus the loco command C_t
(vx, vy, yaw rate, height): what π_auto must send to do the same. A group whose VALID bit
was clear was not commanded, and the robot held its own target, so that target is the
action for it.
"""

from __future__ import annotations

import numpy as np

from homie_common.packet import CommandPacket, Flag
from homie_common.profiles import RobotProfile
from homie_common.state import RobotState

LOCO_NAMES = ("loco.vx", "loco.vy", "loco.yaw_rate", "loco.height")
STATE_KEY, ACTION_KEY = "observation.state", "action"


class FrameBuilder:
    def __init__(self, profile: RobotProfile) -> None:
        self.profile = profile
        names = profile.joint_names
        self.upper = np.concatenate([profile.arm_idx, profile.hand_idx, [profile.waist_yaw_idx]]).astype(np.intp)
        self.state_names = [names[i] for i in self.upper]
        self.action_names = [*self.state_names, *LOCO_NAMES]

    def vectors(self) -> dict[str, list[str]]:
        return {STATE_KEY: self.state_names, ACTION_KEY: self.action_names}

    def check(self, state: RobotState) -> None:
        if state.joint_names is not None and list(state.joint_names) != self.profile.joint_names:
            raise ValueError(f"robot {state.robot} publishes joints {state.joint_names[:3]}..., not the "
                             f"{self.profile.name} profile's order: pass its --profile")

    def build(self, state: RobotState, packet: CommandPacket) -> dict[str, np.ndarray]:
        p = self.profile
        q = np.asarray(state.q, dtype=np.float32)
        target = np.asarray(state.q_target, dtype=np.float32)
        if q.size != len(p.joint_names) or target.size != len(p.joint_names):
            raise ValueError(f"state has {q.size} joints, the profile {len(p.joint_names)}")
        arms = np.asarray(packet.arms) if packet.has(Flag.ARMS_VALID) else target[p.arm_idx]
        hands = p.hands_from_wire(packet.hands) if packet.has(Flag.HANDS_VALID) else target[p.hand_idx]
        waist = packet.waist_yaw if packet.has(Flag.WAIST_VALID) else target[p.waist_yaw_idx]
        loco = np.asarray(packet.loco) if packet.has(Flag.LOCO_VALID) else np.asarray(state.loco)
        action = np.concatenate([arms, hands, [waist], loco]).astype(np.float32)
        return {STATE_KEY: q[self.upper], ACTION_KEY: action}
