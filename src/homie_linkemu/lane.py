"""One direction of the link as pure logic: cut, loss, rate cap, delay line.

No sockets and no clock of its own: the relay passes `now` in, so the same code runs
under a fake clock in unit tests. Order of stages is loss, then the rate cap, then the
air delay, which is how a frame is lost, waits for the medium, then flies.
"""

from __future__ import annotations

import random
from collections import deque
from dataclasses import dataclass, field

from .profiles import LinkProfile

# Drop reasons, as keys of DirectionStats.dropped.
CUT = "cut"
LOSS = "loss"
QUEUE_FULL = "queue_full"
WRITE_ERROR = "write_error"

# A packet due this close to `now` leaves now: select() may wake a little early.
RELEASE_SLACK_S = 50e-6


@dataclass
class DirectionStats:
    """Counters of one direction; `dropped` maps a reason to a packet count."""

    received: int = 0
    relayed: int = 0
    relayed_bytes: int = 0
    dropped: dict[str, int] = field(default_factory=dict)

    def drop(self, reason: str, n: int = 1) -> None:
        if n:
            self.dropped[reason] = self.dropped.get(reason, 0) + n

    @property
    def total_dropped(self) -> int:
        return sum(self.dropped.values())

    def copy(self) -> "DirectionStats":
        return DirectionStats(self.received, self.relayed, self.relayed_bytes, dict(self.dropped))

    def as_dict(self) -> dict[str, object]:
        return {
            "received": self.received,
            "relayed": self.relayed,
            "relayed_bytes": self.relayed_bytes,
            "dropped": dict(self.dropped),
        }


class Lane:
    """Packets go in with `offer`, come out of `pop_due` when their time has come."""

    def __init__(self, profile: LinkProfile, rng: random.Random | None = None) -> None:
        self._rng = rng or random.Random()
        self._profile = profile
        self._cut = False
        self._queue: deque[bytes] = deque()  # waiting for tokens (rate cap)
        self._queue_bytes = 0
        self._tokens = float(profile.burst_bytes)
        self._tokens_at: float | None = None
        self._line: deque[tuple[float, bytes]] = deque()  # (due time, packet), due never decreases
        self._last_due = float("-inf")
        self.stats = DirectionStats()

    @property
    def profile(self) -> LinkProfile:
        return self._profile

    @property
    def is_cut(self) -> bool:
        return self._cut

    @property
    def in_flight(self) -> int:
        return len(self._queue) + len(self._line)

    def set_profile(self, profile: LinkProfile, now: float) -> None:
        """New packets get the new profile; a removed cap releases its queue at once."""
        self._refill(now)
        self._profile = profile
        self._tokens = min(self._tokens, float(profile.burst_bytes))
        if profile.rate_mbit is None:
            while self._queue:
                self._queue_bytes -= len(self._queue[0])
                self._schedule(self._queue.popleft(), now)

    def set_cut(self, on: bool) -> int:
        """Blackhole on/off; switching on also loses what is in the air. Returns packets lost."""
        self._cut = on
        if not on:
            return 0
        lost = len(self._queue) + len(self._line)
        self._queue.clear()
        self._queue_bytes = 0
        self._line.clear()
        self.stats.drop(CUT, lost)
        return lost

    def offer(self, packet: bytes, now: float) -> None:
        self.stats.received += 1
        p = self._profile
        if self._cut:
            self.stats.drop(CUT)
            return
        if p.loss_pct > 0 and self._rng.random() * 100.0 < p.loss_pct:
            self.stats.drop(LOSS)
            return
        if p.rate_mbit is None:
            self._schedule(packet, now)
            return
        if self._queue_bytes + len(packet) > p.queue_bytes:
            self.stats.drop(QUEUE_FULL)
            return
        self._queue.append(packet)
        self._queue_bytes += len(packet)
        self._drain_queue(now)

    def pop_due(self, now: float) -> list[bytes]:
        """Packets whose delay is over, in the order they arrived."""
        self._drain_queue(now)
        out: list[bytes] = []
        limit = now + RELEASE_SLACK_S
        while self._line and self._line[0][0] <= limit:
            out.append(self._line.popleft()[1])
        return out

    def next_event(self, now: float) -> float | None:
        """Absolute time at which `pop_due` next has work, None when idle."""
        times: list[float] = []
        if self._line:
            times.append(self._line[0][0])
        rate = self._profile.rate_bytes_per_s
        if self._queue and rate:
            self._refill(now)
            need = min(len(self._queue[0]), self._profile.burst_bytes) - self._tokens
            times.append(now + max(need, 0.0) / rate)
        return min(times) if times else None

    def note_written(self, packet: bytes) -> None:
        self.stats.relayed += 1
        self.stats.relayed_bytes += len(packet)

    def note_write_error(self) -> None:
        self.stats.drop(WRITE_ERROR)

    # -- stages --------------------------------------------------------------------

    def _refill(self, now: float) -> None:
        rate = self._profile.rate_bytes_per_s
        if self._tokens_at is not None and rate:
            self._tokens = min(float(self._profile.burst_bytes), self._tokens + (now - self._tokens_at) * rate)
        self._tokens_at = now

    def _drain_queue(self, now: float) -> None:
        if not self._queue:
            return
        self._refill(now)
        burst = self._profile.burst_bytes
        while self._queue and self._tokens >= min(len(self._queue[0]), burst):
            packet = self._queue.popleft()
            self._queue_bytes -= len(packet)
            self._tokens -= len(packet)
            self._schedule(packet, now)

    def _schedule(self, packet: bytes, now: float) -> None:
        p = self._profile
        delay_ms = p.delay_ms
        if p.jitter_ms > 0:
            delay_ms += self._rng.uniform(-p.jitter_ms, p.jitter_ms)
        due = now + max(delay_ms, 0.0) / 1000.0
        # In-order release: a packet never overtakes the one before it.
        due = max(due, self._last_due)
        self._last_due = due
        self._line.append((due, packet))
