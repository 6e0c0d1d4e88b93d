"""The robot state message (docs/protocol.md): a msgpack map, arrays as little-endian float32.

`RobotState` is the typed view both sides use; `to_bytes`/`from_bytes` are the only
places that know the wire names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import msgpack
import numpy as np

from homie_common.wire import unpack_map

STATE_VERSION = 1
# docs/protocol.md's v1 modes plus homie's `home`, `engaging` and `engage_blocked` (supervisor.py).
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
    # Once a second: t_applied - t_send (µs) of every packet whose targets reached the PD since.
    applied_samples_us: np.ndarray | None = None
    loop: dict[str, int] = field(default_factory=dict)
    clock_id: str = ""  # the robot host's clock (homie_common.clock.clock_id): equal to ours, offset 0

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
        if self.clock_id:
            msg["clock"] = self.clock_id
        if self.base_vel is not None:
            msg["base_vel"] = pack_array(self.base_vel)
        if self.engage_error is not None:
            msg["engage_error"] = pack_array(self.engage_error)
        if self.latency_samples_us is not None:
            msg["latency_samples_us"] = np.ascontiguousarray(self.latency_samples_us, dtype=_I32).tobytes()
        if self.applied_samples_us is not None:
            msg["applied_samples_us"] = np.ascontiguousarray(self.applied_samples_us, dtype=_I32).tobytes()
        return msgpack.packb(msg, use_bin_type=True)

    @classmethod
    def from_bytes(cls, data: bytes) -> RobotState:
        """Parse a state message; raises ValueError on anything that is not one.

        Every field is checked against the shape the robot sends before it is used, so a
        forged or damaged message is one ValueError for the receiver to count, never a
        KeyError or TypeError deep inside a status line or a web page.
        """
        m = unpack_map(data, "state")
        if m.get("v") != STATE_VERSION:
            raise ValueError(f"not a v{STATE_VERSION} state message")
        check_state_map(m)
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
            base_vel=unpack_array(m["base_vel"]) if m.get("base_vel") is not None else None,
            cmd=None if cmd is None else CommandEcho(**{k: v for k, v in cmd.items() if k in _ECHO_FIELDS}),
            lease_holder=lease.get("holder"),
            lease_epoch=lease.get("epoch", 0),
            lease_name=lease.get("name", ""),
            lease_auto=bool(lease.get("auto", False)),
            engage_error=unpack_array(m["engage_error"]) if m.get("engage_error") is not None else None,
            loco=unpack_array(m.get("loco")),
            counters=m.get("counters", {}),
            latency=m.get("latency", {}),
            latency_samples_us=(
                np.frombuffer(m["latency_samples_us"], dtype=_I32).copy() if m.get("latency_samples_us") is not None else None
            ),
            applied_samples_us=(
                np.frombuffer(m["applied_samples_us"], dtype=_I32).copy() if m.get("applied_samples_us") is not None else None
            ),
            loop=m.get("loop", {}),
            clock_id=m.get("clock", ""),
        )


MAX_TEXT = 1024  # reason, robot id, names: longer is not a state the robot sends
MAX_ARRAY_BYTES = 4 * 1024  # q, dq, q_target: 4 bytes a joint
MAX_SAMPLES_BYTES = 4 * 100_000  # a second of accepted packets at up to 100 kHz
LATENCY_KEYS = ("p50_ns", "p99_ns", "max_ns")


def _bad(what: str) -> ValueError:
    return ValueError(f"state message: {what}")


def _int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _text(m: dict, key: str, required: bool = False, limit: int = MAX_TEXT) -> None:
    if key not in m:
        if required:
            raise _bad(f"no {key!r}")
        return
    if not isinstance(m[key], str) or len(m[key]) > limit:
        raise _bad(f"{key!r} is not a string of at most {limit} characters")


def _array(m: dict, key: str, limit: int = MAX_ARRAY_BYTES, itemsize: int = 4) -> None:
    v = m.get(key)
    if v is None:
        return
    if not isinstance(v, bytes) or len(v) > limit or len(v) % itemsize:
        raise _bad(f"{key!r} is not a packed array of {itemsize}-byte values")


COUNTER_MAPS = ("rejected", "lease")  # the counters that are maps of counts; every other one is a number


def _counters(v: Any, maps: tuple[str, ...] = ()) -> None:
    """Counters are maps of names to finite numbers; the names in `maps` hold such a map instead."""
    if not isinstance(v, dict) or len(v) > 256:
        raise _bad("counters are not a map of names to numbers")
    for k, x in v.items():
        if not isinstance(k, str) or len(k) > 64:
            raise _bad("a counter's name is not a short string")
        if k in maps:
            if not isinstance(x, dict):
                raise _bad(f"counter {k!r} is not a map of counts")
            _counters(x)
        elif not (_num(x) and math.isfinite(x)):
            raise _bad(f"counter {k!r} is not a finite number")


def check_state_map(m: dict) -> None:
    """Raise ValueError unless `m` has the shape `RobotState.to_bytes` gives it."""
    _text(m, "robot", required=True)
    _text(m, "reason")
    _text(m, "clock", limit=64)
    if m.get("mode") not in MODES:
        raise _bad(f"unknown mode {str(m.get('mode'))[:40]!r}")
    if not _int(m.get("t_ns")):
        raise _bad("t_ns is not an integer")
    if not _num(m.get("base_height", 0.0)):
        raise _bad("base_height is not a number")
    for key in ("q", "dq", "q_target", "loco", "base_vel", "engage_error"):
        _array(m, key)
    _array(m, "latency_samples_us", MAX_SAMPLES_BYTES)
    _array(m, "applied_samples_us", MAX_SAMPLES_BYTES)
    names = m.get("joint_names")
    if names is not None and (not isinstance(names, list) or len(names) > 256
                              or not all(isinstance(n, str) and len(n) <= 64 for n in names)):
        raise _bad("joint_names is not a list of short strings")
    imu = m.get("imu") or {}
    if not isinstance(imu, dict):
        raise _bad("imu is not a map")
    _array(imu, "quat")
    _array(imu, "gyro")
    cmd = m.get("cmd")
    if cmd is not None and (not isinstance(cmd, dict) or not all(_int(cmd.get(k, 0)) for k in _ECHO_FIELDS)):
        raise _bad("cmd is not a map of integer stamps")
    lease = m.get("lease") or {}
    if not isinstance(lease, dict):
        raise _bad("lease is not a map")
    holder = lease.get("holder")
    if holder is not None and not (_int(holder) and 0 <= holder <= 0xFFFF):
        raise _bad("lease holder is not a source id")
    if not _int(lease.get("epoch", 0)):
        raise _bad("lease epoch is not an integer")
    _text(lease, "name", limit=64)
    if not isinstance(lease.get("auto", False), bool):
        raise _bad("lease auto is not true or false")
    _counters(m.get("counters", {}), COUNTER_MAPS)
    _counters(m.get("loop", {}))
    latency = m.get("latency", {})
    if not isinstance(latency, dict) or not all(isinstance(k, str) and _int(v) for k, v in latency.items()):
        raise _bad("latency is not a map of integers")
    if latency.get("n") and not all(k in latency for k in LATENCY_KEYS):
        raise _bad(f"latency with samples lacks {', '.join(LATENCY_KEYS)}")


def gravity_xy(quat_wxyz) -> float:
    """|xy| of the unit gravity vector in the pelvis frame, from a state's IMU quaternion:
    0 upright, 1 lying on its side or back (the robot's fall detector and the page both read it)."""
    w, x, y, z = (float(v) for v in quat_wxyz)
    # Third row of R^T (world z axis expressed in the body frame), negated: gravity direction.
    return math.hypot(2.0 * (x * z - w * y), 2.0 * (y * z + w * x))


# A simulated robot's `loop.rtf` (simulated seconds per wall second) below this is shown as a
# warning: the world then moves visibly slower than the operator's hands and scripts.
RTF_WARN_BELOW = 0.9


def realtime_note(loop: dict) -> str:
    """'sim 0.97x real time', with a warning below RTF_WARN_BELOW; '' for a real robot."""
    rtf = loop.get("rtf")
    if rtf is None:
        return ""
    slow = rtf < RTF_WARN_BELOW
    return f"sim {rtf:.2f}x real time" + (" (SLOW: the machine cannot keep up)" if slow else "")


def rejections(counters: dict) -> int:
    """Rejected packets that mean something is wrong: every reason summed, less the
    repeats (the copies a cockpit sends on purpose with --copies, counted as stale_seq)."""
    return sum((counters.get("rejected") or {}).values()) - int(counters.get("repeats", 0))


@dataclass(frozen=True)
class SimWorld:
    """Which world a sim state's qpos belongs to: a scene and its robots in order (None: one robot alone)."""

    scene: str
    robots: tuple[str, ...]


@dataclass(frozen=True)
class SimTask:
    """A task scene's episode as the simulator judges it from the true state (homie_sim.tasks)."""

    name: str
    seed: int
    episode: int  # resets since the robot started
    success: bool
    holding_s: float  # how long the success condition has held now
    detail: str


def pack_sim_state(t_ns: int, sim_time: float, qpos: np.ndarray, world: SimWorld | None = None,
                   task: SimTask | None = None) -> bytes:
    """`homie/<robot>/sim/state`: {v, t_ns, sim_time, qpos (float64 little-endian)[, scene, robots][, task]}."""
    m = {"v": STATE_VERSION, "t_ns": t_ns, "sim_time": sim_time, "qpos": np.ascontiguousarray(qpos, "<f8").tobytes()}
    if world is not None:
        m["scene"], m["robots"] = world.scene, list(world.robots)
    if task is not None:
        m["task"] = {"name": task.name, "seed": task.seed, "episode": task.episode, "success": task.success,
                     "holding_s": task.holding_s, "detail": task.detail}
    return msgpack.packb(m)


def unpack_sim_task(data: bytes) -> SimTask | None:
    """The task episode a sim state reports (None for a scene without a task); ValueError if malformed."""
    try:
        t = msgpack.unpackb(data, raw=False).get("task")
        if t is None:
            return None
        return SimTask(str(t["name"]), int(t["seed"]), int(t["episode"]), bool(t["success"]), float(t["holding_s"]),
                       str(t["detail"]))
    except Exception as exc:
        raise ValueError(f"not a sim state message with a task: {exc}") from exc


def unpack_sim_state(data: bytes) -> tuple[int, float, np.ndarray, SimWorld | None]:
    """(t_ns, sim_time, qpos, world); raises ValueError on anything else."""
    try:
        m = msgpack.unpackb(data, raw=False)
        world = SimWorld(str(m["scene"]), tuple(str(r) for r in m["robots"])) if "scene" in m else None
        return int(m["t_ns"]), float(m["sim_time"]), np.frombuffer(m["qpos"], dtype="<f8").copy(), world
    except Exception as exc:
        raise ValueError(f"not a sim state message: {exc}") from exc
