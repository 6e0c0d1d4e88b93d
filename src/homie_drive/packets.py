"""Turn teleop frames into command packets: sequence, lease epoch, flags, encoding.

Pure and Zenoh-free; the publisher loop owns timing and the session. Once the lease's
secret is known (`key`), every packet is an authenticated v2 one tagged with it.
"""

from __future__ import annotations

import time

import numpy as np

from homie_drive.frame import TeleopFrame
from homie_common.packet import CommandPacket, Flag, encode
from homie_common.profiles import RobotProfile


class PacketBuilder:
    def __init__(self, profile: RobotProfile, source_id: int, auto: bool = False) -> None:
        self.profile = profile
        self.source_id = source_id
        self.auto = auto
        self.epoch = 0
        self.key: bytes | None = None  # the lease secret; None: plain v1 packets
        self.seq = 0
        self.last_t_send_ns = 0  # the send stamp of the packet `build` returned last
        self._zero_arms = (0.0,) * 14
        self._zero_hands = (0,) * 14
        self._zero_loco = (0.0, 0.0, 0.0, profile.loco.default_height)

    def build(self, frame: TeleopFrame) -> bytes:
        flags = Flag.SOURCE_AUTO if self.auto else Flag(0)
        if frame.estop:
            flags |= Flag.ESTOP
        loco, arms, hands, waist = self._zero_loco, self._zero_arms, self._zero_hands, 0.0
        if frame.loco is not None:
            flags |= Flag.LOCO_VALID
            loco = tuple(float(x) for x in frame.loco)
        if frame.arms is not None:
            flags |= Flag.ARMS_VALID
            arms = tuple(float(x) for x in frame.arms)
        if frame.hands is not None:
            flags |= Flag.HANDS_VALID
            hands = self.profile.hands_to_wire(np.asarray(frame.hands))
        if frame.waist_yaw is not None:
            flags |= Flag.WAIST_VALID
            waist = float(frame.waist_yaw)
        self.last_t_send_ns = time.time_ns()
        packet = CommandPacket(
            flags=int(flags),
            source_id=self.source_id,
            lease_epoch=self.epoch,
            seq=self.seq,
            t_send_ns=self.last_t_send_ns,
            loco=loco,
            arms=arms,
            hands=hands,
            waist_yaw=waist,
        )
        self.seq = (self.seq + 1) & 0xFFFFFFFF
        return encode(packet, self.key)
