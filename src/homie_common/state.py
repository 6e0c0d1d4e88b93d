"""The robot state message (PROTOCOL.md): a msgpack map, arrays as little-endian float32.

`RobotState` is the typed view both sides use; `to_bytes`/`from_bytes` are the only
places that know the wire names.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import msgpack
import numpy as np

from homie_common.wire import unpack_map

STATE_VERSION = 1
# PROTOCOL.md's modes plus homie's `home`, `engaging` and `engage_blocked` (supervisor.py).
MODES = ("idle", "stand", "teleop", "auto", "hold", "damping", "estop", "fallen", "home", "engaging", "engage_blocked")
_F32 = np.dtype("<f4")
_I32 = np.dtype("<i4")


def pack_array(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype=_F32).tobytes()


def unpack_array(b: bytes | None) -> np.ndarray:
    return np.frombuffer(b or b"", dtype=_F32).copy()


@dataclass
class CommandEcho:
    """The last accepted packet's identity and per-stage times: what a latency probe reads.

    t_send_ns is the sender's clock; the others are the robot's: received, validated,
    applied to the PD targets (0 until the control loop has applied it).
    """

    seq: int = 0
    source_id: int = 0
    t_send_ns: int = 0
    t_recv_ns: int = 0
    t_validated_ns: int = 0
    t_applied_ns: int = 0


_ECHO_FIELDS = set(CommandEcho.__dataclass_fields__)


@dataclass
class RobotState:
    robot: str
    t_ns: int
    mode: str
    reason: str = ""
    joint_names: list[str] | None = None
    q: np.ndarray = field(default_factory=lambda: np.zeros(0, _F32))
    dq: np.ndarray = field(default_factory=lambda: np.zeros(0, _F32))
    q_target: np.ndarray = field(default_factory=lambda: np.zeros(0, _F32))
    imu_quat: np.ndarray = field(default_factory=lambda: np.array([1, 0, 0, 0], _F32))
    imu_gyro: np.ndarray = field(default_factory=lambda: np.zeros(3, _F32))
    base_height: float = 0.0
    base_vel: np.ndarray | None = None  # m/s, world frame, where the backend knows it
    cmd: CommandEcho | None = None
    lease_holder: int | None = None
    lease_epoch: int = 0
    lease_name: str = ""
    lease_auto: bool = False
    engage_error: np.ndarray | None = None  # per arm joint, rad, while engage_blocked
    loco: np.ndarray = field(default_factory=lambda: np.zeros(4, _F32))  # C_t being applied
    counters: dict[str, Any] = field(default_factory=dict)
    latency: dict[str, int] = field(default_factory=dict)  # summary of the samples below
    # Once a second: t_recv - t_send (µs) of every packet accepted since the previous one.
    latency_samples_us: np.ndarray | None = None
    loop: dict[str, int] = field(default_factory=dict)

    def to_bytes(self) -> bytes:
        msg: dict[str, Any] = {
            "v": STATE_VERSION,
            "robot": self.robot,
            "t_ns": self.t_ns,
            "mode": self.mode,
            "reason": self.reason,
            "q": pack_array(self.q),
            "dq": pack_array(self.dq),
            "q_target": pack_array(self.q_target),
            "imu": {"quat": pack_array(self.imu_quat), "gyro": pack_array(self.imu_gyro)},
            "base_height": float(self.base_height),
            "cmd": None if self.cmd is None else vars(self.cmd),
            "lease": {"holder": self.lease_holder, "epoch": self.lease_epoch, "name": self.lease_name, "auto": self.lease_auto},
            "loco": pack_array(self.loco),
            "counters": self.counters,
            "latency": self.latency,
            "loop": self.loop,
        }
        if self.joint_names is not None:
            msg["joint_names"] = self.joint_names
        if self.base_vel is not None:
            msg["base_vel"] = pack_array(self.base_vel)
        if self.engage_error is not None:
            msg["engage_error"] = pack_array(self.engage_error)
        if self.latency_samples_us is not None:
            msg["latency_samples_us"] = np.ascontiguousarray(self.latency_samples_us, dtype=_I32).tobytes()
        return msgpack.packb(msg, use_bin_type=True)

    @classmethod
    def from_bytes(cls, data: bytes) -> RobotState:
        """Parse a state message; raises ValueError on anything that is not one."""
        m = unpack_map(data, "state")
        if m.get("v") != STATE_VERSION:
            raise ValueError(f"not a v{STATE_VERSION} state message")
        imu = m.get("imu") or {}
        lease = m.get("lease") or {}
        cmd = m.get("cmd")
        return cls(
            robot=m["robot"],
            t_ns=m["t_ns"],
            mode=m["mode"],
            reason=m.get("reason", ""),
            joint_names=m.get("joint_names"),
            q=unpack_array(m.get("q")),
            dq=unpack_array(m.get("dq")),
            q_target=unpack_array(m.get("q_target")),
            imu_quat=unpack_array(imu.get("quat")),
            imu_gyro=unpack_array(imu.get("gyro")),
            base_height=m.get("base_height", 0.0),
            base_vel=unpack_array(m["base_vel"]) if "base_vel" in m else None,
            cmd=None if cmd is None else CommandEcho(**{k: v for k, v in cmd.items() if k in _ECHO_FIELDS}),
            lease_holder=lease.get("holder"),
            lease_epoch=lease.get("epoch", 0),
            lease_name=lease.get("name", ""),
            lease_auto=bool(lease.get("auto", False)),
            engage_error=unpack_array(m["engage_error"]) if "engage_error" in m else None,
            loco=unpack_array(m.get("loco")),
            counters=m.get("counters", {}),
            latency=m.get("latency", {}),
            latency_samples_us=(
                np.frombuffer(m["latency_samples_us"], dtype=_I32).copy() if "latency_samples_us" in m else None
            ),
            loop=m.get("loop", {}),
        )


def rejections(counters: dict) -> int:
    """Rejected packets that mean something is wrong: every reason summed, less the
    repeats (the copies a cockpit sends on purpose with --copies, counted as stale_seq)."""
    return sum((counters.get("rejected") or {}).values()) - int(counters.get("repeats", 0))


@dataclass(frozen=True)
class SimWorld:
    """Which world a sim state's qpos belongs to: a scene and its robots in order (None: one robot alone)."""

    scene: str
    robots: tuple[str, ...]


def pack_sim_state(t_ns: int, sim_time: float, qpos: np.ndarray, world: SimWorld | None = None) -> bytes:
    """`homie/<robot>/sim/state`: {v, t_ns, sim_time, qpos (float64 little-endian)[, scene, robots]}."""
    m = {"v": STATE_VERSION, "t_ns": t_ns, "sim_time": sim_time, "qpos": np.ascontiguousarray(qpos, "<f8").tobytes()}
    if world is not None:
        m["scene"], m["robots"] = world.scene, list(world.robots)
    return msgpack.packb(m)


def unpack_sim_state(data: bytes) -> tuple[int, float, np.ndarray, SimWorld | None]:
    """(t_ns, sim_time, qpos, world); raises ValueError on anything else."""
    try:
        m = msgpack.unpackb(data, raw=False)
        world = SimWorld(str(m["scene"]), tuple(str(r) for r in m["robots"])) if "scene" in m else None
        return int(m["t_ns"]), float(m["sim_time"]), np.frombuffer(m["qpos"], dtype="<f8").copy(), world
    except Exception as exc:
        raise ValueError(f"not a sim state message: {exc}") from exc
