"""Command intake: every received packet is judged here, and only accepted ones count.

Runs on the receive thread, once per packet. A rejected packet touches nothing but its
counter; an accepted one replaces `latest` and joins `recent`, from which the control loop
takes the next packet to apply before each physics step (`next_after`).
Clamping is judged per packet here so `clamped` counts packets, as docs/protocol.md says.

Only authenticated (v2) packets are accepted unless the robot was started to accept plain
v1 ones too: a v2 packet must carry the tag of the current lease's secret, which only the
holder's acquire was answered with. The tag is checked before the sequence, so a forgery
cannot move the sequence window and lock the holder out.
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from homie_common.packet import VERSION_AUTH, CommandPacket, Flag, RejectReason, authentic, decode
from homie_common.profiles import RobotProfile
from homie_common.stats import LatencyLog
from homie_robot.lease import LeaseArbiter

log = logging.getLogger("homie.robot")
SEQ_MOD = 1 << 32
SEQ_HALF = 1 << 31
CLAMP_TOLERANCE = 1e-6  # rad, m, m/s: well above float32 rounding of values near 1
RECENT = 16  # accepted packets kept for a control loop catching up: 32 ms at 500 Hz


def seq_newer(seq: int, last: int) -> bool:
    """True if `seq` comes after `last` in 32-bit serial arithmetic (RFC 1982 style)."""
    d = (seq - last) % SEQ_MOD
    return 0 < d < SEQ_HALF


@dataclass
class AcceptedCommand:
    """An accepted packet, with its fields clamped to the robot's limits."""

    packet: CommandPacket
    t_recv_ns: int
    mono_ns: int
    loco: np.ndarray
    arms: np.ndarray
    hands: np.ndarray  # rad
    waist_yaw: float
    # Per-stage wall-clock times on the robot, for latency probes (received is t_recv_ns).
    t_validated_ns: int = 0
    t_applied_ns: int = 0  # set by the control loop when the targets reach the PD


@dataclass
class IntakeCounters:
    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=lambda: {r.value: 0 for r in RejectReason})
    clamped: int = 0
    # Of the stale_seq rejections, the byte-for-byte copies of the last accepted packet: a
    # cockpit sending each packet twice (--copies 2), not a replay or a reorder.
    repeats: int = 0
    errors: int = 0  # packets the intake raised on (a bug), dropped; the first is logged
    rx_restarts: int = 0  # times the receive loop itself failed and started reading again

    def as_dict(self) -> dict:
        return {"accepted": self.accepted, "rejected": dict(self.rejected), "clamped": self.clamped,
                "repeats": self.repeats, "errors": self.errors, "rx_restarts": self.rx_restarts}


class CommandIntake:
    def __init__(self, profile: RobotProfile, lease: LeaseArbiter, accept_plain: bool = False) -> None:
        self.profile = profile
        self.lease = lease
        self.accept_plain = accept_plain  # v1 packets (CRC, no tag) too: anyone on the bus can forge those
        self.counters = IntakeCounters()
        self.latency = LatencyLog()
        self.latest: AcceptedCommand | None = None
        # The last few accepted packets, oldest first: a control loop that fell a step behind
        # applies each in turn (`next_after`) rather than only the newest.
        self.recent: collections.deque[AcceptedCommand] = collections.deque(maxlen=RECENT)
        self.arrived = threading.Event()  # set on every accepted packet: a paced physics step may go at once
        self._lock = threading.Lock()
        self._last_seq: int | None = None
        self._seq_epoch: int | None = None
        self._last_bytes = b""
        self._arm_lo = profile.lower[profile.arm_idx]
        self._arm_hi = profile.upper[profile.arm_idx]
        self._loco_lo = profile.loco.lower()
        self._loco_hi = profile.loco.upper()
        w = profile.waist_yaw_idx
        self._waist_lo, self._waist_hi = profile.lower[w], profile.upper[w]

    def offer(self, data: bytes, t_recv_ns: int | None = None) -> RejectReason | None:
        """Judge one payload; returns the rejection reason, or None if accepted."""
        t_recv_ns = time.time_ns() if t_recv_ns is None else t_recv_ns
        result = decode(data)
        with self._lock:
            if isinstance(result, RejectReason):
                return self._reject(result)
            p = result
            if p.version != VERSION_AUTH and not self.accept_plain:
                return self._reject(RejectReason.UNAUTHENTICATED)
            if not self.lease.allows(p.source_id, p.lease_epoch):
                return self._reject(RejectReason.NOT_OWNER)
            if p.version == VERSION_AUTH and not authentic(data, self.lease.packet_key()):
                return self._reject(RejectReason.MAC)
            if self._seq_epoch != self.lease.epoch:
                self._seq_epoch, self._last_seq = self.lease.epoch, None
            if self._last_seq is not None and not seq_newer(p.seq, self._last_seq):
                if p.seq == self._last_seq and data == self._last_bytes:
                    self.counters.repeats += 1
                return self._reject(RejectReason.STALE_SEQ)
            self._last_seq, self._last_bytes = p.seq, bytes(data)
            self.counters.accepted += 1
            self.latency.add(t_recv_ns - p.t_send_ns)
            self.latest = self._clamp(p, t_recv_ns)
            self.recent.append(self.latest)
        self.arrived.set()
        return None

    def count_error(self) -> None:
        """A packet the intake raised on: counted, the first one logged with its traceback."""
        with self._lock:
            self.counters.errors += 1
            first = self.counters.errors == 1
        if first:
            log.exception("a command packet made the intake raise; it and any like it are dropped and counted")

    def count_restart(self) -> int:
        with self._lock:
            self.counters.rx_restarts += 1
            return self.counters.rx_restarts

    def _reject(self, reason: RejectReason) -> RejectReason:
        self.counters.rejected[reason.value] += 1
        return reason

    def _clamp(self, p: CommandPacket, t_recv_ns: int) -> AcceptedCommand:
        loco_raw = np.array(p.loco)
        arms_raw = np.array(p.arms)
        loco = np.clip(loco_raw, self._loco_lo, self._loco_hi)
        arms = np.clip(arms_raw, self._arm_lo, self._arm_hi)
        waist = min(max(p.waist_yaw, self._waist_lo), self._waist_hi)
        # float32 rounding puts a limit sent exactly (0.74 m) a hair outside it: not a clamp.
        tol = CLAMP_TOLERANCE
        clamped = (
            (p.has(Flag.LOCO_VALID) and np.abs(loco - loco_raw).max() > tol)
            or (p.has(Flag.ARMS_VALID) and np.abs(arms - arms_raw).max() > tol)
            or (p.has(Flag.WAIST_VALID) and abs(waist - p.waist_yaw) > tol)
        )
        if clamped:
            self.counters.clamped += 1
        hands = self.profile.hands_from_wire(p.hands)  # in range by construction of the u16 encoding
        return AcceptedCommand(p, t_recv_ns, time.monotonic_ns(), loco, arms, hands, waist, time.time_ns())

    def next_after(self, applied: AcceptedCommand | None, now_ns: int, max_age_ns: int,
                   usable: Callable[[AcceptedCommand], bool]) -> AcceptedCommand | None:
        """The packet to apply next: the oldest usable one accepted after `applied` that is
        younger than `max_age_ns`, else the newest usable one; None if `applied` is the newest.

        Why not always the newest: a cockpit may send as fast as the physics steps (500 Hz),
        so now and then two packets land within one step, and the older one would never
        reach the PD. Taken in turn, each packet gets a step; the age limit keeps a burst
        after a stall from being replayed late (0: the newest only; the controller passes 0
        too while packets come nearly as fast as the PD steps: docs/benchmarks.md has what
        each costs). Cheap enough for every physics step.
        `now_ns` is on the clock of the packets' `mono_ns`.
        """
        newer = []  # newest first, back to the one applied: usually none or one
        with self._lock:
            for c in reversed(self.recent):
                if c is applied:
                    break
                newer.append(c)
        after = [c for c in reversed(newer) if usable(c)]
        if not after:
            return None
        for c in after[:-1]:
            if now_ns - c.mono_ns < max_age_ns:
                return c
        return after[-1]

    def arrival_hz(self) -> float:
        """Packets accepted per second over the recent ones (0 with fewer than two)."""
        with self._lock:
            if len(self.recent) < 2:
                return 0.0
            first, last = self.recent[0].mono_ns, self.recent[-1].mono_ns
            n = len(self.recent)
        return (n - 1) * 1e9 / (last - first) if last > first else float("inf")

    def snapshot(self) -> tuple[AcceptedCommand | None, dict]:
        with self._lock:
            return self.latest, self.counters.as_dict()

    def drain_latency(self) -> np.ndarray:
        """Latencies (ns) of packets accepted since the previous call."""
        with self._lock:
            return self.latency.drain()
