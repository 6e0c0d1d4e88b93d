"""The command path, stage by stage, measured by the cockpit while it drives.

The cockpit knows when each frame's device reading was taken, when it was mapped to
joint targets and when its packet was sent; the robot echoes, in its state, the last
accepted packet with its received, validated and applied-to-PD times. Joining the two by
seq gives every hop. The one hop that crosses machines (sent -> received) is corrected
by the clock offset estimated from the same echoes (`homie_common.clock`). It costs one
ring-buffer write per packet and one lookup per state message, so it stays on.
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass

import numpy as np

from homie_common.clock import OffsetEstimator, same_clock
from homie_common.state import RobotState

STAGES = ("sample_to_mapped", "mapped_to_sent", "sent_to_received", "received_to_validated",
          "validated_to_applied", "sample_to_applied")
RING = 4096  # packets remembered: 4 s at 1 kHz, far longer than any echo takes


@dataclass(frozen=True)
class SentRecord:
    seq: int
    t_sample_ns: int
    t_mapped_ns: int
    t_send_ns: int


class CommandStages:
    """Per-stage latencies of the last `window` echoed packets, in ms."""

    def __init__(self, source_id: int, window: int = 500) -> None:
        self.source_id = source_id
        self._ring: list[SentRecord | None] = [None] * RING
        self._rows: deque[tuple[float, ...]] = deque(maxlen=window)
        self._offset = OffsetEstimator()
        self._last_seq: int | None = None
        self._same_clock = False  # the robot's states name this host's clock: offset 0
        # sent -> PD target of every packet the robot applied (its applied_samples_us, once a
        # second): the echoes see one packet per state, the newest then, a biased sample at 500 Hz
        self._applied_ms: deque[float] = deque(maxlen=5000)
        self._lock = threading.Lock()

    def sent(self, seq: int, t_sample_ns: int, t_mapped_ns: int, t_send_ns: int) -> None:
        """Called by the sender loop for every packet put."""
        self._ring[seq % RING] = SentRecord(seq, t_sample_ns, t_mapped_ns, t_send_ns)

    def on_state(self, state: RobotState, t_arrive_ns: int) -> None:
        """Called for every state message (StateWatch listener)."""
        if state.applied_samples_us is not None and state.applied_samples_us.size:
            theta_ms = 0.0 if same_clock(state.clock_id) else self._offset.offset_ns / 1e6
            with self._lock:
                self._applied_ms.extend((state.applied_samples_us / 1000.0 - theta_ms).tolist())
        echo = state.cmd
        if echo is None or echo.source_id != self.source_id or not echo.t_applied_ns:
            return
        rec = self._ring[echo.seq % RING]
        if rec is None or rec.seq != echo.seq or rec.t_send_ns != echo.t_send_ns:
            return  # not ours, or overwritten: the ring has moved on
        with self._lock:
            if echo.seq == self._last_seq:
                return  # the same packet echoed by a later state: one row per packet
            self._last_seq = echo.seq
            self._same_clock = same_clock(state.clock_id)
            self._offset.add(echo.t_send_ns, echo.t_recv_ns, state.t_ns, t_arrive_ns)
            theta = 0.0 if self._same_clock else self._offset.offset_ns
            ns = (
                rec.t_mapped_ns - rec.t_sample_ns,
                rec.t_send_ns - rec.t_mapped_ns,
                echo.t_recv_ns - theta - rec.t_send_ns,
                echo.t_validated_ns - echo.t_recv_ns,
                echo.t_applied_ns - echo.t_validated_ns,
                echo.t_applied_ns - theta - rec.t_sample_ns,
            )
            self._rows.append(tuple(v / 1e6 for v in ns))

    def summary(self) -> dict:
        """{stage: {p50, p99} ms} over the window, the clock offset and the sample count."""
        with self._lock:
            rows = np.array(self._rows, dtype=float).reshape(-1, len(STAGES))
            offset_ms = 0.0 if self._same_clock else self._offset.offset_ns / 1e6
            applied = np.array(self._applied_ms, dtype=float)
        if rows.shape[0] == 0:
            return {"n": 0, "clock_offset_ms": None, "stages_ms": {}}
        p = np.percentile(rows, [50, 99], axis=0)
        every = ({"n": int(applied.size), "p50": round(float(np.percentile(applied, 50)), 3),
                  "p99": round(float(np.percentile(applied, 99)), 3)} if applied.size else {"n": 0})
        return {
            "sent_to_applied_every_packet_ms": every,
            "n": int(rows.shape[0]),
            "clock_offset_ms": round(offset_ms, 3),
            "same_clock": self._same_clock,
            "stages_ms": {name: {"p50": round(float(p[0, i]), 3), "p99": round(float(p[1, i]), 3)}
                          for i, name in enumerate(STAGES)},
        }
