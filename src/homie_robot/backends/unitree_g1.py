"""The real G1 (29 DoF) with Dex3-1 hands through Unitree's SDK (unitree_sdk2py), low level.

Written to the SDK's documented DDS messages: `rt/lowcmd` (unitree_hg LowCmd_: mode_pr,
mode_machine, 35 motor_cmd {mode, q, dq, tau, kp, kd}, crc), `rt/lowstate` (LowState_:
mode_machine, imu_state {quaternion wxyz, gyroscope}, motor_state {q, dq}), and per hand
`rt/dex3/<side>/cmd` / `rt/dex3/<side>/state` (HandCmd_ / HandState_, 7 motors each). The
G1's motor index order is the profile's body order (legs, waist, arms); Dex3 motors are
in the packet's hand order.

The SDK is an optional dependency imported only when this backend is chosen (it needs
CycloneDDS's C library). `UnitreeSdk` is the narrow seam the backend uses, so the tests
drive it with a message-level fake; on a robot `load_unitree_sdk()` fills it from the
real package.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from homie_common.profiles import RobotProfile
from homie_robot.backends import BackendReading

G1_MOTORS = 35  # slots in LowCmd_; the 29-DoF G1 uses the first 29
HAND_MOTORS = 7
MOTOR_ENABLE = 1
PR_MODE = 0  # ankle and waist in pitch/roll (serial) mode, as the G1 examples use
LOWCMD, LOWSTATE = "rt/lowcmd", "rt/lowstate"
HAND_CMD, HAND_STATE = "rt/dex3/{side}/cmd", "rt/dex3/{side}/state"


@dataclass
class UnitreeSdk:
    """The parts of unitree_sdk2py this backend uses."""

    init: Callable[[int, str | None], None]  # ChannelFactoryInitialize(domain, interface)
    publisher: Callable[[str, type], Any]  # ChannelPublisher(topic, type) with Init(), Write(msg)
    subscriber: Callable[[str, type], Any]  # ChannelSubscriber(topic, type) with Init(handler, depth)
    LowCmd: type
    LowState: type
    HandCmd: type
    HandState: type
    new_low_cmd: Callable[[], Any]  # unitree_hg_msg_dds__LowCmd_()
    new_hand_cmd: Callable[[], Any]  # unitree_hg_msg_dds__HandCmd_()
    crc: Callable[[Any], int]  # CRC().Crc(msg)


class SdkMissing(RuntimeError):
    pass


def load_unitree_sdk() -> UnitreeSdk:
    try:
        from unitree_sdk2py.core.channel import ChannelFactoryInitialize, ChannelPublisher, ChannelSubscriber
        from unitree_sdk2py.idl.default import unitree_hg_msg_dds__HandCmd_, unitree_hg_msg_dds__LowCmd_
        from unitree_sdk2py.idl.unitree_hg.msg.dds_ import HandCmd_, HandState_, LowCmd_, LowState_
        from unitree_sdk2py.utils.crc import CRC
    except ImportError as exc:
        raise SdkMissing(
            f"the real G1 backend needs Unitree's SDK ({exc}); install unitree_sdk2_python and CycloneDDS "
            "on the robot PC (see Unitree's instructions), or run with --sim"
        ) from None
    crc = CRC()
    return UnitreeSdk(
        init=ChannelFactoryInitialize,
        publisher=ChannelPublisher,
        subscriber=ChannelSubscriber,
        LowCmd=LowCmd_,
        LowState=LowState_,
        HandCmd=HandCmd_,
        HandState=HandState_,
        new_low_cmd=unitree_hg_msg_dds__LowCmd_,
        new_hand_cmd=unitree_hg_msg_dds__HandCmd_,
        crc=crc.Crc,
    )


def hand_motor_mode(index: int) -> int:
    """Dex3 motor mode byte: id in the low nibble, status 'enabled' (1) above it, no timeout."""
    return (index & 0x0F) | (0x01 << 4)


LOWCMD_HZ = 500  # the G1's low-level command rate: `step` sends a period's worth, targets updated between


class UnitreeG1Backend:
    """RobotBackend for the physical G1: `set_targets` fills the messages, `step` sends them.

    Within a control period `step` sends `rt/lowcmd` (and the hands' commands) at 500 Hz,
    asking the controller's hook before each for the newest arm, hand and waist targets,
    as the simulator asks before each physics step; the controller paces the hook.
    """

    def __init__(self, profile: RobotProfile, sdk: UnitreeSdk, interface: str | None = None, domain: int = 0,
                 state_timeout_s: float = 2.0) -> None:
        self.profile = profile
        self.sdk = sdk
        n_body = len(profile.joints) - len(profile.hand_idx)
        self._body = np.arange(n_body)  # the G1's motor index = the profile's body order
        half = len(profile.hand_idx) // 2
        self._hands = {"left": profile.hand_idx[:half], "right": profile.hand_idx[half:]}
        sdk.init(domain, interface)
        self._low_pub = sdk.publisher(LOWCMD, sdk.LowCmd)
        self._low_pub.Init()
        self._hand_pub = {s: sdk.publisher(HAND_CMD.format(side=s), sdk.HandCmd) for s in self._hands}
        for p in self._hand_pub.values():
            p.Init()
        self._lock = threading.Lock()
        self._low_state: Any = None
        self._hand_state: dict[str, Any] = {}
        self._have_state = threading.Event()
        self._subs = [sdk.subscriber(LOWSTATE, sdk.LowState)]
        self._subs[0].Init(self._on_low_state, 10)
        for side in self._hands:
            sub = sdk.subscriber(HAND_STATE.format(side=side), sdk.HandState)
            sub.Init(lambda msg, side=side: self._on_hand_state(side, msg), 10)
            self._subs.append(sub)
        if not self._have_state.wait(state_timeout_s):
            raise RuntimeError(f"no {LOWSTATE} from the G1 within {state_timeout_s:g} s (network interface {interface!r}?)")
        self._cmd = sdk.new_low_cmd()
        self._hand_cmd = {s: sdk.new_hand_cmd() for s in self._hands}
        # profile joint index -> (hand side, motor k) for the hands; body joints are their own motor index
        self._hand_motor = {int(j): (side, k) for side, idx in self._hands.items() for k, j in enumerate(idx)}
        self.t = 0.0
        self.writes = 0  # rt/lowcmd messages sent

    def _on_low_state(self, msg: Any) -> None:
        with self._lock:
            self._low_state = msg
        self._have_state.set()

    def _on_hand_state(self, side: str, msg: Any) -> None:
        with self._lock:
            self._hand_state[side] = msg

    def set_targets(self, q_target: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> None:
        cmd = self._cmd
        with self._lock:
            cmd.mode_machine = self._low_state.mode_machine  # echo the robot's, as the SDK requires
        cmd.mode_pr = PR_MODE
        for i in self._body:
            m = cmd.motor_cmd[int(i)]
            m.mode, m.q, m.dq, m.tau = MOTOR_ENABLE, float(q_target[i]), 0.0, 0.0
            m.kp, m.kd = float(kp[i]), float(kd[i])
        for side, idx in self._hands.items():
            hc = self._hand_cmd[side]
            for k, j in enumerate(idx):
                m = hc.motor_cmd[k]
                m.mode, m.q, m.dq, m.tau = hand_motor_mode(k), float(q_target[j]), 0.0, 0.0
                m.kp, m.kd = float(kp[j]), float(kd[j])

    def substeps(self, dt: float) -> int:
        return max(1, int(round(dt * LOWCMD_HZ)))

    def step(self, dt: float, between=None) -> None:
        """Send the current targets, at 500 Hz through the period when given `between`; the
        robot's own motor drivers run the PD."""
        for i in range(self.substeps(dt) if between is not None else 1):
            if i:
                new = between()
                if new is not None:
                    self._set_q(*new)
            self._write()
        self.t += dt

    def _set_q(self, idx: np.ndarray, q: np.ndarray) -> None:
        """New position targets for some joints, gains and modes as `set_targets` left them."""
        for j, value in zip(idx, q):
            hand = self._hand_motor.get(int(j))
            motor = self._hand_cmd[hand[0]].motor_cmd[hand[1]] if hand else self._cmd.motor_cmd[int(j)]
            motor.q = float(value)

    def _write(self) -> None:
        self._cmd.crc = self.sdk.crc(self._cmd)
        self._low_pub.Write(self._cmd)
        for side, p in self._hand_pub.items():
            p.Write(self._hand_cmd[side])
        self.writes += 1

    def read(self) -> BackendReading:
        n = len(self.profile.joints)
        q, dq = np.zeros(n), np.zeros(n)
        with self._lock:
            low, hands = self._low_state, dict(self._hand_state)
        for i in self._body:
            q[i], dq[i] = low.motor_state[int(i)].q, low.motor_state[int(i)].dq
        for side, idx in self._hands.items():
            hs = hands.get(side)
            if hs is not None:
                for k, j in enumerate(idx):
                    q[j], dq[j] = hs.motor_state[k].q, hs.motor_state[k].dq
        imu = low.imu_state
        return BackendReading(
            q=q,
            dq=dq,
            imu_quat=np.array(imu.quaternion, dtype=float),
            imu_gyro=np.array(imu.gyroscope, dtype=float),
            base_height=float("nan"),  # not measured on hardware
            sim_time=self.t,
        )

    def close(self) -> None:
        for s in self._subs:
            close = getattr(s, "Close", None)
            if close is not None:
                close()
