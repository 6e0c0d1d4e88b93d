"""Command-path latency from the robot's state echoes, with the clock offset estimated.

Each state message echoes the last accepted packet: t_send (sender's clock), and the
robot's received / validated / applied times; the state itself is stamped t_state by the
robot and arrives here at t_arrive. With the probe on the sender's machine (same clock
as the cockpit), that is an NTP-style exchange:

    offset  = ((t_recv - t_send) + (t_state - t_arrive)) / 2     (robot clock - ours)
    rtt     = (t_arrive - t_send) - (t_state - t_recv)           (minus the robot's hold time)
    one-way = (t_recv - t_send) - offset

The median offset over the run is used, so one-way figures hold across machines whose
clocks disagree, as long as the path is about symmetric. A robot on this host (its state
names our clock) has offset 0 exactly; otherwise the report gives the bound the fastest
echo puts on the offset, and says when that bound is wider than 0.1 ms
(`homie_common.clock`).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np
import zenoh

from homie_common.clock import bounded_offset, ntp_offset, same_clock
from homie_common.keys import RobotKeys
from homie_common.state import RobotState
from homie_probe.until import listen_until


@dataclass
class EchoSample:
    seq: int
    t_send: int
    t_recv: int
    t_validated: int
    t_applied: int
    t_state: int
    t_arrive: int


@dataclass
class LatencyProbe:
    """Collects one sample per newly echoed packet; `report()` turns them into figures."""

    samples: list[EchoSample] = field(default_factory=list)
    robot_side_us: list[np.ndarray] = field(default_factory=list)  # every packet, t_recv - t_send
    accepted: list[int] = field(default_factory=list)
    bad_states: int = 0
    clock_ids: set[str] = field(default_factory=set)  # the robot's clock, as its states name it
    _last_seq: int | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def on_state(self, payload: bytes, t_arrive: int) -> None:
        try:
            s = RobotState.from_bytes(payload)
        except (ValueError, KeyError, TypeError):
            self.bad_states += 1
            return
        with self._lock:
            self.clock_ids.add(s.clock_id)
            self.accepted.append(int(s.counters.get("accepted", 0)))
            if s.latency_samples_us is not None and s.latency_samples_us.size:
                self.robot_side_us.append(s.latency_samples_us)
            c = s.cmd
            if c is None or c.seq == self._last_seq:
                return
            self._last_seq = c.seq
            self.samples.append(EchoSample(c.seq, c.t_send_ns, c.t_recv_ns, c.t_validated_ns, c.t_applied_ns, s.t_ns, t_arrive))

    def report(self) -> dict:
        with self._lock:
            samples = list(self.samples)
            robot_side = np.concatenate(self.robot_side_us) if self.robot_side_us else np.zeros(0)
            accepted = list(self.accepted)
        if len(samples) < 2:
            return {"echoes": len(samples), "error": "fewer than 2 echoed packets: is a cockpit sending?"}
        a = np.array([[x.t_send, x.t_recv, x.t_validated, x.t_applied, x.t_state, x.t_arrive] for x in samples], dtype=np.int64)
        send, recv, valid, applied, state, arrive = a.T
        offset = ntp_offset(send, recv, state, arrive)
        one_clock = len(self.clock_ids) == 1 and same_clock(next(iter(self.clock_ids)))
        best, bound = bounded_offset(send, recv, state, arrive)
        theta = 0.0 if one_clock else float(np.median(offset))
        one_way = (recv - send - theta) / 1e3
        rtt = ((arrive - send) - (state - recv)) / 1e3
        has_applied = applied > 0
        seqs = np.array([x.seq for x in samples])
        span = int((seqs[-1] - seqs[0]) % (1 << 32)) + 1
        return {
            "echoes": len(samples),
            "clock_offset_us": {"median": theta / 1e3, "iqr": float(np.subtract(*np.percentile(offset, [75, 25])) / 1e3),
                                "same_clock": one_clock, "estimated": float(np.median(offset)) / 1e3,
                                "fastest_echo": best / 1e3, "bound": 0.0 if one_clock else bound / 1e3},
            "one_way_us": pct(one_way),
            "rtt_us": pct(rtt),
            "received_to_validated_us": pct((valid - recv) / 1e3),
            "validated_to_applied_us": pct((applied[has_applied] - valid[has_applied]) / 1e3) if has_applied.any() else {},
            "robot_side_all_packets_us": pct(robot_side) if robot_side.size else {},
            "delivery": (accepted[-1] - accepted[0]) / max(1, span - 1) if len(accepted) > 1 else None,
        }


def pct(v: np.ndarray) -> dict:
    v = np.asarray(v, dtype=float)
    if v.size == 0:
        return {}
    p = np.percentile(v, [50, 95, 99])
    return {"n": int(v.size), "p50": float(p[0]), "p95": float(p[1]), "p99": float(p[2]), "max": float(v.max())}


def probe_latency(session: zenoh.Session, robot: str, duration_s: float, stop: threading.Event,
                  count: int | None = None) -> LatencyProbe:
    """Listen for `duration_s`, or until `count` packets have been echoed."""
    probe = LatencyProbe()

    def on_sample(sample: zenoh.Sample) -> None:
        probe.on_state(sample.payload.to_bytes(), time.time_ns())

    sub = session.declare_subscriber(RobotKeys(robot).state, on_sample)
    try:
        listen_until(stop, duration_s, count, lambda: len(probe.samples))
    finally:
        sub.undeclare()
    return probe
