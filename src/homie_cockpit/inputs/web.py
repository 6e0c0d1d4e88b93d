"""`--input web`: drive from the operator page, its keyboard or a gamepad standing in for the pedals.

The page sends what the operator's hands ask for about 20 times a second while it has
focus and the control token: the loco command C_t = [vx, vy, yaw rate, height], an arm
pose from the profile's presets, the hands open or closed. The page is the device, so it
behaves like one: a command older than `STALE_S` (the tab lost focus, the network
stalled, the browser froze) is a released pedal, zero velocity at the last height, never
the last speed held on. Values are clipped to the profile's limits here, whatever the
page sent.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from homie_common.profiles import RobotProfile
from homie_drive.frame import TeleopFrame

STALE_S = 0.5  # no drive message for this long: the pedals are let go


class BrowserInput:
    name = "web"

    def __init__(self, profile: RobotProfile) -> None:
        self.profile = profile
        self.loco = np.array([0.0, 0.0, 0.0, profile.loco.default_height])
        self.arms: np.ndarray | None = None
        self.hands: np.ndarray | None = None
        self._poses = list(profile.arm_poses.values())
        self._at = -math.inf  # monotonic time of the newest drive message
        self._lock = threading.Lock()
        self.messages = 0
        self.refused = 0  # drive messages that were not the shape the page sends

    def start(self) -> None:
        pass

    def on_drive(self, msg: dict) -> str | None:
        """One drive message from the page; the reason when it is refused."""
        loco = msg.get("loco")
        if not (isinstance(loco, list) and len(loco) == 4 and all(isinstance(x, (int, float)) and math.isfinite(x)
                                                                    for x in loco)):
            self.refused += 1
            return "drive needs loco: [vx, vy, yaw rate, height], four finite numbers"
        pose, hands = msg.get("arm_pose"), msg.get("hands")
        lim = self.profile.loco
        with self._lock:
            self.loco[:] = np.clip(np.asarray(loco, dtype=float), lim.lower(), lim.upper())
            if isinstance(pose, int) and 1 <= pose <= len(self._poses):
                self.arms = np.array(self._poses[pose - 1])
            if hands in ("open", "closed"):
                hp = self.profile.hand_poses
                self.hands = np.array(hp[f"left_{hands}"] + hp[f"right_{hands}"])
            self._at = time.monotonic()
            self.messages += 1
        return None

    def read(self, t: float) -> TeleopFrame | None:
        with self._lock:
            loco = self.loco.copy()
            if time.monotonic() - self._at > STALE_S:
                loco[:3] = 0.0
            return TeleopFrame(loco=loco, arms=None if self.arms is None else self.arms.copy(),
                               hands=None if self.hands is None else self.hands.copy())

    def health(self) -> str:
        age = time.monotonic() - self._at
        return "no drive messages yet" if math.isinf(age) else \
            f"{'live' if age <= STALE_S else 'released (page silent)'}, last {age:.1f} s ago, {self.messages} messages"

    def close(self) -> None:
        pass
