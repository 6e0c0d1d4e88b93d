"""The robot's messages out, from a thread of their own: a publish never holds up the control loop.

Why: one `put` of the state took 12 ms once, as a cockpit began to drive (the session busy
with the cockpit's new declarations, it seems), and the physics steps of that period
waited behind it, so five of the operator's packets never reached the PD. Here the control
loop only appends; this thread publishes, in order. Bounded: should the session stall for
longer than the queue lasts (256 messages, about 2.5 s of the robot's output), the oldest
go first, counted and logged once.
"""

from __future__ import annotations

import collections
import logging
import threading
from typing import Any

log = logging.getLogger("homie.robot")
JOIN_S = 1.0


class Outbox:
    def __init__(self, maxlen: int = 256) -> None:
        self.maxlen = maxlen
        self.dropped = 0  # messages dropped because the queue was full
        self.failed = 0  # puts that raised (the session closing under us)
        self._q: collections.deque[tuple[Any, bytes]] = collections.deque()
        self._cv = threading.Condition()
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="robot-outbox", daemon=True)
        self._thread.start()

    def put(self, publisher: Any, payload: bytes) -> None:
        """Queue `payload` for `publisher.put`; returns at once."""
        with self._cv:
            if len(self._q) >= self.maxlen:
                self._q.popleft()
                self.dropped += 1
                if self.dropped == 1:
                    log.warning("the robot's outgoing messages backed up past %d: dropping the oldest, counted",
                                self.maxlen)
            self._q.append((publisher, payload))
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._q and not self._stop:
                    self._cv.wait()
                if not self._q:
                    return
                publisher, payload = self._q.popleft()
            try:
                publisher.put(payload)
            except Exception:  # noqa: BLE001 - a closing session; the next message may still go
                self.failed += 1
                if self.failed == 1:
                    log.exception("publishing a robot message failed (counting further ones silently)")

    def close(self) -> None:
        """Publish what is queued (for at most a second), then stop."""
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join(JOIN_S)
