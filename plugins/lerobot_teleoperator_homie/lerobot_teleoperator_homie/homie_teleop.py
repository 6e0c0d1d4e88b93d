"""A homie cockpit input behind LeRobot's teleoperator seam.

`get_action` reads the input at the time since `connect` and turns its `TeleopFrame` into
LeRobot's action dict (arm and hand joints by name, in radians, and the loco command
C_t). LeRobot's recorder wants every action feature in every frame, so a group the input
has never given (a script without hands, a keyboard before an arm pose is chosen) is the
profile's default pose (standing, zero velocity) until it does; the robot's engage gate
still refuses arms far from where its own are.
"""

from __future__ import annotations

import time

import numpy as np
from lerobot.teleoperators.teleoperator import Teleoperator

from homie_cockpit.inputs import make_input
from homie_common.profiles import load_profile
from lerobot_teleoperator_homie.config_homie_teleop import HomieTeleopConfig

LOCO = ("vx", "vy", "yaw_rate", "height")


class HomieTeleop(Teleoperator):
    config_class = HomieTeleopConfig
    name = "homie"

    def __init__(self, config: HomieTeleopConfig) -> None:
        super().__init__(config)
        self.config = config
        self.profile = load_profile(config.profile)
        pr = self.profile
        self.arm_names = [pr.joint_names[i] for i in pr.arm_idx]
        self.hand_names = [pr.joint_names[i] for i in pr.hand_idx]
        self._device = None
        self._t0 = 0.0
        q = pr.default_pose
        self._last: dict = {**{f"{j}.pos": float(q[i]) for j, i in zip(self.arm_names + self.hand_names,
                                                                      list(pr.arm_idx) + list(pr.hand_idx))},
                            **dict(zip(LOCO, (0.0, 0.0, 0.0, pr.loco.default_height)))}

    @property
    def action_features(self) -> dict:
        return {**{f"{j}.pos": float for j in self.arm_names + self.hand_names}, **{k: float for k in LOCO}}

    @property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._device is not None

    @property
    def is_calibrated(self) -> bool:
        return True  # homie's devices keep their own calibration (homie-cockpit calibrate)

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    def connect(self, calibrate: bool = True) -> None:
        self._device = make_input(self.config.input, self.config.arg, self.profile)
        self._device.start()
        self._t0 = time.monotonic()

    def get_action(self) -> dict:
        frame = self._device.read(time.monotonic() - self._t0)
        if frame is None:  # a script that ended holds its last pose
            return dict(self._last)
        out: dict = dict(self._last)
        if frame.arms is not None:
            out.update({f"{j}.pos": float(v) for j, v in zip(self.arm_names, np.asarray(frame.arms))})
        if frame.hands is not None:
            out.update({f"{j}.pos": float(v) for j, v in zip(self.hand_names, np.asarray(frame.hands))})
        if frame.loco is not None:
            out.update({k: float(v) for k, v in zip(LOCO, frame.loco)})
        self._last = out
        return out

    def send_feedback(self, feedback: dict) -> None:
        pass

    def disconnect(self) -> None:
        if self._device is not None:
            self._device.close()
            self._device = None
