"""The real G1 (29 DoF) with Dex3-1 hands, at the low level over DDS, as Unitree's SDK speaks it.

Topics and messages are the G1's own (`homie_robot.g1dds`: `rt/lowcmd` LowCmd_ with its
CRC, `rt/lowstate` LowState_, per hand `rt/dex3/<side>/cmd` and `.../state`), registered
with the message types of Unitree's Python SDK on CycloneDDS; samples are encoded in numpy
(the binding's field-by-field serializer would take most of a core at 500 Hz). The same
code drives `homie-robot --sim --dds`, which is how it is tested.

Within a control period `step` sends `rt/lowcmd` (and the hands' commands) at 500 Hz,
asking the controller's hook before each for the newest arm, hand and waist targets, as
the simulator asks before each physics step; the controller paces the hook.

The watchdog on the robot's state: no `rt/lowstate` for `hold_after_s` and the backend
keeps sending the last command the robot answered, whatever the controller asks (its
targets would come from a stale state); for `damp_after_s` and it sends damping (kp 0,
kd on) and says so in its reading, which the controller latches as a damping stop.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from homie_common.profiles import RobotProfile
from homie_robot.backends import BackendReading
from homie_robot.g1dds import messages as m
from homie_robot.g1dds.config import DdsConfig
from homie_robot.g1dds.topics import HAND_CMD, HAND_STATE, LOWCMD, LOWSTATE, G1Map
from homie_robot.g1dds.transport import DdsNode

MOTOR_ENABLE = 1
PR_MODE = 0  # ankle and waist in pitch/roll (serial) mode, as the G1 examples use
LOWCMD_HZ = 500  # the G1's low-level command rate: `step` sends a period's worth, targets updated between


class UnitreeG1Backend:
    """RobotBackend for the G1: `set_targets` fills the commands, `step` sends them."""

    def __init__(self, profile: RobotProfile, node: DdsNode, cfg: DdsConfig, own_node: bool = True) -> None:
        self.profile, self.cfg = profile, cfg
        self._node = node if own_node else None  # closed with the backend
        self.map = G1Map(profile)
        self._lock = threading.Lock()
        self._low: tuple[bytes, int] | None = None  # newest rt/lowstate, arrival (monotonic ns)
        self._hand: dict[str, bytes] = {}
        self._have_state = threading.Event()
        self._lowstate_type, self._handstate_type = node.types["LowState_"], node.types["HandState_"]
        self._low_pub = node.writer(LOWCMD, "LowCmd_")
        self._hand_pub = {s: node.writer(HAND_CMD.format(side=s), "HandCmd_") for s in self.map.hands}
        self._subs = [node.reader(LOWSTATE, "LowState_", self._on_low_state)]
        for side in self.map.hands:
            self._subs.append(node.reader(HAND_STATE.format(side=side), "HandState_",
                                          lambda data, _t, side=side: self._on_hand_state(side, data)))
        if not self._have_state.wait(cfg.state_timeout_s):
            raise RuntimeError(f"no {LOWSTATE} from the G1 within {cfg.state_timeout_s:g} s on DDS domain {cfg.domain}, "
                               f"interface {cfg.interface or 'chosen by CycloneDDS'} (is the robot on that network?)")
        self._last = self._low_state()
        if self._last is None:
            raise RuntimeError(f"the first {LOWSTATE} was not a G1's (or failed its CRC)")
        self._cmd = m.LOW_CMD.new()
        self._cmd.set("mode_pr", PR_MODE)
        self._cmd.set_at("motor_cmd.mode", self.map.body_motor, MOTOR_ENABLE)
        self._hand_cmd = {s: m.HAND_CMD.new() for s in self.map.hands}
        for h in self._hand_cmd.values():
            h.set("motor_cmd.mode", [m.hand_motor_mode(k) for k in range(m.HAND_MOTORS)])
        # profile joint -> (message, motor) for the hook's partial updates
        self._where = {int(j): (self._cmd, int(k)) for j, k in zip(self.map.body, self.map.body_motor)}
        for side, idx in self.map.hands.items():
            self._where.update({int(j): (self._hand_cmd[side], k) for k, j in enumerate(idx)})
        self._held: tuple[bytes, dict[str, bytes]] | None = None  # what the robot last answered
        self._damping = self._damping_bytes()
        self.watchdog = ""  # "", "hold" or "damping": what the lowstate watchdog sends now
        self.t = 0.0
        self.writes = 0  # rt/lowcmd messages sent
        self.bad_state = 0  # rt/lowstate samples that were not a G1's, or failed their CRC

    def _on_low_state(self, data: bytes, t_ns: int) -> None:
        with self._lock:
            self._low = (data, t_ns)
        self._have_state.set()

    def _on_hand_state(self, side: str, data: bytes) -> None:
        with self._lock:
            self._hand[side] = data

    def _state_age_s(self) -> float:
        with self._lock:
            t = self._low[1]
        return (time.monotonic_ns() - t) / 1e9

    def _low_state(self) -> m.Message | None:
        with self._lock:
            data = self._low[0]
        msg = m.decode(m.LOW_STATE, data, self._lowstate_type)
        if msg is None or not m.crc_ok(msg):
            self.bad_state += 1
            return None
        return msg

    def set_targets(self, q_target: np.ndarray, kp: np.ndarray, kd: np.ndarray) -> None:
        body, motors = self.map.body, self.map.body_motor
        state = self._low_state()
        if state is not None:  # echo the robot's own, as the G1 requires
            self._cmd.set("mode_machine", state.get("mode_machine")[0])
        self._cmd.set_at("motor_cmd.q", motors, q_target[body])
        self._cmd.set_at("motor_cmd.kp", motors, kp[body])
        self._cmd.set_at("motor_cmd.kd", motors, kd[body])
        for side, idx in self.map.hands.items():
            h = self._hand_cmd[side]
            h.set("motor_cmd.q", q_target[idx])
            h.set("motor_cmd.kp", kp[idx])
            h.set("motor_cmd.kd", kd[idx])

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
            msg, k = self._where[int(j)]
            msg.set_at("motor_cmd.q", [k], value)

    def _write(self) -> None:
        age = self._state_age_s()
        if age < self.cfg.hold_after_s:
            self.watchdog = ""
            low = m.seal(self._cmd).tobytes()
            hands = {s: h.tobytes() for s, h in self._hand_cmd.items()}
            self._held = (low, hands)
        elif age < self.cfg.damp_after_s:
            self.watchdog = "hold"
            low, hands = self._held or self._damping
        else:
            self.watchdog = "damping"
            low, hands = self._damping
        self._low_pub.write(low)
        for side, p in self._hand_pub.items():
            p.write(hands[side])
        self.writes += 1

    def _damping_bytes(self) -> tuple[bytes, dict[str, bytes]]:
        """Every motor enabled with kp 0 and the profile's kd: the robot goes limp slowly."""
        low = m.LOW_CMD.new()
        low.set("mode_pr", PR_MODE)
        state = self._low_state()
        if state is not None:
            low.set("mode_machine", state.get("mode_machine")[0])
        low.set_at("motor_cmd.mode", self.map.body_motor, MOTOR_ENABLE)
        low.set_at("motor_cmd.kd", self.map.body_motor, self.profile.kd[self.map.body])
        hands = {}
        for side, idx in self.map.hands.items():
            h = m.HAND_CMD.new()
            h.set("motor_cmd.mode", [m.hand_motor_mode(k) for k in range(m.HAND_MOTORS)])
            h.set("motor_cmd.kd", self.profile.kd[idx])
            hands[side] = h.tobytes()
        return m.seal(low).tobytes(), hands

    def read(self) -> BackendReading:
        n = len(self.profile.joints)
        q, dq = np.zeros(n), np.zeros(n)
        state = self._low_state()
        if state is not None:
            self._last = state
        low = self._last
        motors = self.map.body_motor
        q[self.map.body] = low.get("motor_state.q")[motors]
        dq[self.map.body] = low.get("motor_state.dq")[motors]
        with self._lock:
            hands = dict(self._hand)
        for side, idx in self.map.hands.items():
            hs = m.decode(m.HAND_STATE, hands[side], self._handstate_type) if side in hands else None
            if hs is not None:
                q[idx] = hs.get("motor_state.q")
                dq[idx] = hs.get("motor_state.dq")
        return BackendReading(
            q=q,
            dq=dq,
            imu_quat=low.get("imu_state.quaternion").astype(float),
            imu_gyro=low.get("imu_state.gyroscope").astype(float),
            base_height=float("nan"),  # not measured on hardware
            sim_time=self.t,
            watchdog=self.watchdog,
        )

    def close(self) -> None:
        if self._node is not None:
            self._node.close()
