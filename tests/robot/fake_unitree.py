"""A message-level stand-in for unitree_sdk2py, and a G1 behind it (the MuJoCo model).

The messages carry the SDK's field names (unitree_hg LowCmd_/LowState_/HandCmd_/HandState_);
channels deliver copies by topic name, like DDS; the CRC is a real CRC-32 over the
command's fields, checked by the fake robot, so a backend that forgets it is caught.
"""

from __future__ import annotations

import copy
import struct
import threading
import zlib
from dataclasses import dataclass, field

import numpy as np

from homie_robot.backends.mujoco_sim import MujocoBackend
from homie_robot.backends.unitree_g1 import UnitreeSdk


@dataclass
class MotorCmd_:
    mode: int = 0
    q: float = 0.0
    dq: float = 0.0
    tau: float = 0.0
    kp: float = 0.0
    kd: float = 0.0


@dataclass
class LowCmd_:
    mode_pr: int = 0
    mode_machine: int = 0
    motor_cmd: list = field(default_factory=lambda: [MotorCmd_() for _ in range(35)])
    crc: int = 0


@dataclass
class MotorState_:
    q: float = 0.0
    dq: float = 0.0


@dataclass
class IMUState_:
    quaternion: list = field(default_factory=lambda: [1.0, 0.0, 0.0, 0.0])
    gyroscope: list = field(default_factory=lambda: [0.0, 0.0, 0.0])


@dataclass
class LowState_:
    mode_machine: int = 0
    imu_state: IMUState_ = field(default_factory=IMUState_)
    motor_state: list = field(default_factory=lambda: [MotorState_() for _ in range(35)])


@dataclass
class HandCmd_:
    motor_cmd: list = field(default_factory=lambda: [MotorCmd_() for _ in range(7)])


@dataclass
class HandState_:
    motor_state: list = field(default_factory=lambda: [MotorState_() for _ in range(7)])


def fake_crc(cmd: LowCmd_) -> int:
    body = struct.pack("<BB", cmd.mode_pr & 0xFF, cmd.mode_machine & 0xFF)
    for m in cmd.motor_cmd:
        body += struct.pack("<B5f", m.mode & 0xFF, m.q, m.dq, m.tau, m.kp, m.kd)
    return zlib.crc32(body)


class Bus:
    """Topics to handlers; Write delivers a copy synchronously, as a DDS reader would see it."""

    def __init__(self) -> None:
        self.handlers: dict[str, list] = {}
        self.domain: tuple | None = None

    def init(self, domain: int, interface: str | None) -> None:
        self.domain = (domain, interface)

    def publisher(self, topic: str, msg_type: type):
        bus = self

        class Pub:
            def Init(self) -> None:
                pass

            def Write(self, msg) -> bool:
                assert isinstance(msg, msg_type), f"{topic}: wrote {type(msg).__name__}, not {msg_type.__name__}"
                for h in bus.handlers.get(topic, []):
                    h(copy.deepcopy(msg))
                return True

        return Pub()

    def subscriber(self, topic: str, msg_type: type):
        bus = self

        class Sub:
            def Init(self, handler, depth: int = 10) -> None:
                bus.handlers.setdefault(topic, []).append(handler)

        return Sub()

    def sdk(self) -> UnitreeSdk:
        return UnitreeSdk(self.init, self.publisher, self.subscriber, LowCmd_, LowState_, HandCmd_, HandState_,
                          LowCmd_, HandCmd_, fake_crc)


class FakeG1:
    """The robot side: takes rt/lowcmd and the Dex3 commands, steps MuJoCo 20 ms, publishes state."""

    MODE_MACHINE = 5

    def __init__(self, bus: Bus, sim: MujocoBackend, step_per_command: float = 0.02) -> None:
        """`step_per_command`: simulated seconds per rt/lowcmd (0.002 for a 500 Hz command stream)."""
        self.bus, self.sim, self.step_per_command = bus, sim, step_per_command
        self.arm_targets: list[np.ndarray] = []  # the arms' q of every command, in order
        pr = sim.profile
        self.n_body = len(pr.joints) - len(pr.hand_idx)
        self.q, self.kp, self.kd = pr.default_pose.copy(), pr.kp.copy(), pr.kd.copy()
        self.bad_crc = 0
        self.mode_machine_seen: set[int] = set()
        self.commands = 0
        bus.subscriber("rt/lowcmd", LowCmd_).Init(self._on_low)
        for side, idx in (("left", pr.hand_idx[:7]), ("right", pr.hand_idx[7:])):
            bus.subscriber(f"rt/dex3/{side}/cmd", HandCmd_).Init(lambda m, idx=idx: self._on_hand(idx, m))
        self._pub = bus.publisher("rt/lowstate", LowState_)
        self._hand_pub = {s: bus.publisher(f"rt/dex3/{s}/state", HandState_) for s in ("left", "right")}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.publish()
        # Like the robot, stream state on its own (here at 100 Hz) whether or not anyone commands.
        threading.Thread(target=self._stream, daemon=True).start()

    def _stream(self) -> None:
        while not self._stop.wait(0.01):
            with self._lock:
                self.publish()

    def close(self) -> None:
        self._stop.set()

    def _on_hand(self, idx, msg: HandCmd_) -> None:
        for k, j in enumerate(idx):
            self.q[j], self.kp[j], self.kd[j] = msg.motor_cmd[k].q, msg.motor_cmd[k].kp, msg.motor_cmd[k].kd

    def _on_low(self, msg: LowCmd_) -> None:
        with self._lock:
            self._apply(msg)

    def _apply(self, msg: LowCmd_) -> None:
        if msg.crc != fake_crc(msg):
            self.bad_crc += 1
            return  # the real robot ignores a command with a wrong CRC
        self.commands += 1
        self.mode_machine_seen.add(msg.mode_machine)
        for i in range(self.n_body):
            m = msg.motor_cmd[i]
            if m.mode == 1:
                self.q[i], self.kp[i], self.kd[i] = m.q, m.kp, m.kd
        self.arm_targets.append(self.q[self.sim.profile.arm_idx].copy())
        self.sim.set_targets(self.q, self.kp, self.kd)
        self.sim.step(self.step_per_command)
        self.publish()

    def publish(self) -> None:
        r, pr = self.sim.read(), self.sim.profile
        st = LowState_(mode_machine=self.MODE_MACHINE)
        st.imu_state.quaternion = list(r.imu_quat)
        st.imu_state.gyroscope = list(r.imu_gyro)
        for i in range(self.n_body):
            st.motor_state[i] = MotorState_(float(r.q[i]), float(r.dq[i]))
        self._pub.Write(st)
        for side, idx in (("left", pr.hand_idx[:7]), ("right", pr.hand_idx[7:])):
            hs = HandState_([MotorState_(float(r.q[j]), float(r.dq[j])) for j in idx])
            self._hand_pub[side].Write(hs)
        self.last_reading = r

    def base_velocity(self) -> np.ndarray:
        return self.last_reading.base_lin_vel
