"""The user-space relay: one thread moving packets between two TUN fds through Lanes.

One thread with select() (microsecond timeouts, unlike epoll's milliseconds) keeps
release times accurate to a fraction of a millisecond and makes ordering trivially
correct. A lock guards the lanes so cut/profile/stats can be called from any thread.
"""

from __future__ import annotations

import os
import random
import select
import sys
import threading
import time
from dataclasses import dataclass

from .lane import DirectionStats, Lane
from .profiles import LinkProfile

READ_SIZE = 65536
READ_BATCH = 64  # packets read from one fd before serving the other one
IDLE_WAKE_S = 0.5


@dataclass(frozen=True)
class Leg:
    """One direction: packets read from `src_fd` are written to `dst_fd`."""

    name: str
    src_fd: int
    dst_fd: int


class Relay:
    """Start with `start()`, stop with `stop()`; lanes are addressed by leg name."""

    def __init__(self, legs: list[Leg], profile: LinkProfile, seed: int | None = None) -> None:
        master = random.Random(seed)
        self._legs = legs
        self._lanes = {p.name: Lane(profile, random.Random(master.getrandbits(64))) for p in legs}
        self._lock = threading.Lock()
        self._wake_r, self._wake_w = os.pipe2(os.O_NONBLOCK | os.O_CLOEXEC)
        self._stop = False
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    # -- control (any thread) --------------------------------------------------------

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="linkemu-relay", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop = True
        self._wake()
        if self._thread is not None:
            self._thread.join(timeout)
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._wake_r = self._wake_w = -1

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def set_profile(self, profile: LinkProfile, names: list[str] | None = None) -> None:
        now = time.monotonic()
        with self._lock:
            for name in names or list(self._lanes):
                self._lanes[name].set_profile(profile, now)
        self._wake()

    def set_cut(self, on: bool, names: list[str] | None = None) -> None:
        with self._lock:
            for name in names or list(self._lanes):
                self._lanes[name].set_cut(on)
        self._wake()

    def profiles(self) -> dict[str, LinkProfile]:
        with self._lock:
            return {n: lane.profile for n, lane in self._lanes.items()}

    def cuts(self) -> dict[str, bool]:
        with self._lock:
            return {n: lane.is_cut for n, lane in self._lanes.items()}

    def stats(self) -> dict[str, DirectionStats]:
        with self._lock:
            return {n: lane.stats.copy() for n, lane in self._lanes.items()}

    def _wake(self) -> None:
        try:
            os.write(self._wake_w, b"x")
        except (BlockingIOError, OSError):
            pass  # pipe full (a wake-up is pending anyway) or closed at stop

    # -- relay thread ----------------------------------------------------------------

    def _run(self) -> None:
        try:
            self._loop()
        except BaseException as exc:  # shown by stats/status; the link goes dark
            self.error = exc
            print(f"homie-linkemu: relay stopped: {exc!r}", file=sys.stderr)

    def _loop(self) -> None:
        by_src = {leg.src_fd: leg for leg in self._legs}
        fds = [self._wake_r, *by_src]
        while not self._stop:
            now = time.monotonic()
            with self._lock:
                times = [t for lane in self._lanes.values() if (t := lane.next_event(now)) is not None]
            timeout = IDLE_WAKE_S if not times else min(max(min(times) - now, 0.0), IDLE_WAKE_S)
            readable, _, _ = select.select(fds, [], [], timeout)
            if self._wake_r in readable:
                self._drain_wake()
            now = time.monotonic()
            with self._lock:
                for fd in readable:
                    leg = by_src.get(fd)
                    if leg is not None:
                        self._read_batch(leg, now)
                for leg in self._legs:
                    self._write_due(leg, time.monotonic())

    def _drain_wake(self) -> None:
        try:
            while os.read(self._wake_r, 4096):
                pass
        except BlockingIOError:
            pass

    def _read_batch(self, leg: Leg, now: float) -> None:
        lane = self._lanes[leg.name]
        for _ in range(READ_BATCH):
            try:
                packet = os.read(leg.src_fd, READ_SIZE)
            except BlockingIOError:
                return
            if not packet:
                return
            lane.offer(packet, now)

    def _write_due(self, leg: Leg, now: float) -> None:
        lane = self._lanes[leg.name]
        for packet in lane.pop_due(now):
            try:
                os.write(leg.dst_fd, packet)
            except OSError:
                lane.note_write_error()
            else:
                lane.note_written(packet)
