"""The robot side of LeRobot's loop, spoken in homie's wire contract.

`connect` takes the robot's lease as an operator would (liveliness token, acquire, the
lease secret that tags every packet); `send_action` is one command packet through the
robot's own validation, engage gate and slew limits; `get_observation` is the newest
robot state and camera frame. Nothing here can do what a homie cockpit cannot.
"""

from __future__ import annotations

import threading
from typing import Any

import cv2
import numpy as np
from lerobot.robots.robot import Robot

from homie_common import qos
from homie_common.keys import RobotKeys, source_instance
from homie_common.lease import LeaseRequest
from homie_common.profiles import load_profile
from homie_common.session import ZenohOptions, open_session
from homie_common.video import VideoReceiver
from homie_drive.config import random_source_id
from homie_drive.frame import TeleopFrame
from homie_drive.lease_client import acquire, lease_request
from homie_drive.packets import PacketBuilder
from homie_drive.status import StateWatch
from lerobot_robot_homie.config_homie_robot import HomieRobotConfig

LOCO = ("vx", "vy", "yaw_rate", "height")


class HomieRobot(Robot):
    config_class = HomieRobotConfig
    name = "homie"

    def __init__(self, config: HomieRobotConfig) -> None:
        super().__init__(config)
        self.config = config
        self.profile = load_profile(config.profile)
        pr = self.profile
        self.joints = [pr.joint_names[i] for i in np.concatenate([pr.arm_idx, pr.hand_idx])]
        self.cameras: dict = {}  # lerobot-record asks; homie's camera comes over the wire instead
        self._session = self._watch = self._video = self._pub = self._token = None
        self._builder: PacketBuilder | None = None
        self._secret: bytes | None = None
        self._stop = threading.Event()

    # ---- what LeRobot sees ----------------------------------------------------------
    @property
    def observation_features(self) -> dict:
        out: dict[str, Any] = {f"{j}.pos": float for j in self.joints}
        if self.config.camera:
            out[self.config.camera] = (self.config.height, self.config.width, 3)
        return out

    @property
    def action_features(self) -> dict:
        return {**{f"{j}.pos": float for j in self.joints}, **{k: float for k in LOCO}}

    @property
    def is_connected(self) -> bool:
        return self._builder is not None

    @property
    def is_calibrated(self) -> bool:
        return True  # the robot calibrates itself; a homie cockpit's devices have their own calibration

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    # ---- the link -------------------------------------------------------------------
    def connect(self, calibrate: bool = True) -> None:
        cfg = self.config
        source = cfg.source_id if cfg.source_id is not None else random_source_id()
        keys = RobotKeys(cfg.robot)
        self._session = open_session(ZenohOptions(connect=[cfg.connect]))
        self._token = self._session.liveliness().declare_token(keys.alive("cockpit", source_instance(source)))
        self._watch = StateWatch(self._session, keys)
        self._video = VideoReceiver(self._session, cfg.robot, cfg.camera) if cfg.camera else None
        reply = acquire(self._session, keys, source, cfg.name, cfg.lease_wait_s, self._stop)
        self._secret = reply.secret
        self._pub = qos.COMMAND.publisher(self._session, keys.cmd)
        builder = PacketBuilder(self.profile, source)
        builder.epoch, builder.key = reply.epoch, reply.secret
        self._builder = builder

    def disconnect(self) -> None:
        if self._builder is None:
            return
        keys, b = RobotKeys(self.config.robot), self._builder
        lease_request(self._session, keys, LeaseRequest("release", b.source_id, self.config.name, secret=self._secret), 0.5)
        self._builder = None
        if self._video is not None:
            self._video.close()
        self._token.undeclare()
        self._session.close()

    # ---- the loop -------------------------------------------------------------------
    def get_observation(self) -> dict:
        state = self._watch.poll()
        obs: dict[str, Any] = {}
        if state is not None and state.joint_names is not None:
            self._names = state.joint_names
        names = getattr(self, "_names", self.profile.joint_names)
        q = np.asarray(state.q) if state is not None else np.zeros(len(names))
        for j in self.joints:
            obs[f"{j}.pos"] = float(q[names.index(j)]) if state is not None else float("nan")
        if self.config.camera:
            f = self._video.latest() if self._video is not None else None
            size = (self.config.width, self.config.height)
            img = np.zeros((self.config.height, self.config.width, 3), np.uint8) if f is None or f.image is None \
                else cv2.cvtColor(cv2.resize(f.image, size) if (f.width, f.height) != size else f.image, cv2.COLOR_BGR2RGB)
            obs[self.config.camera] = img
        return obs

    def send_action(self, action: dict) -> dict:
        """One packet: each group (arms, hands, loco) the action gives whole is valid in it; a
        group it leaves out is not, and the robot keeps those targets, as with a cockpit."""
        pr = self.profile

        def group(keys: list[str]):
            return np.array([float(action[k]) for k in keys]) if all(k in action for k in keys) else None
        frame = TeleopFrame(arms=group([f"{pr.joint_names[i]}.pos" for i in pr.arm_idx]),
                            hands=group([f"{pr.joint_names[i]}.pos" for i in pr.hand_idx]),
                            loco=group(list(LOCO)))
        self._pub.put(self._builder.build(frame))
        return action
