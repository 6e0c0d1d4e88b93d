"""The G1's DDS topic names, and which homie joint is which G1 motor."""

from __future__ import annotations

import numpy as np

from homie_common.profiles import RobotProfile
from homie_robot.g1dds.messages import G1_MOTORS, HAND_MOTORS

LOWCMD, LOWSTATE = "rt/lowcmd", "rt/lowstate"
HAND_CMD, HAND_STATE = "rt/dex3/{side}/cmd", "rt/dex3/{side}/state"


class G1Map:
    """The profile's body joints are the G1's motors 0..n-1 in order (legs, waist, arms);
    each Dex3-1's 7 motors are that hand's joints in the profile's hand order, left first."""

    def __init__(self, profile: RobotProfile) -> None:
        n_body = len(profile.joints) - len(profile.hand_idx)
        if n_body > G1_MOTORS:
            raise ValueError(f"profile {profile.name} has {n_body} body joints; a G1 has {G1_MOTORS} motor slots")
        self.body = np.arange(n_body)  # profile joint indices
        self.body_motor = np.arange(n_body)  # their G1 motor numbers
        half = len(profile.hand_idx) // 2
        self.hands = {"left": np.asarray(profile.hand_idx[:half]), "right": np.asarray(profile.hand_idx[half:])}
        for side, idx in self.hands.items():
            if len(idx) != HAND_MOTORS:
                raise ValueError(f"profile {profile.name}: the {side} hand has {len(idx)} joints, a Dex3-1 has {HAND_MOTORS}")
