"""Keeping a camera open, and handing only the newest frame on.

`ReopeningSource` turns a camera that is missing or goes away into "no frame now" plus a
retry every `retry_s`, logging each kind of failure once until the camera works again,
so an unplugged camera neither crashes the service nor floods its log. `LatestFrame` is
a one-slot mailbox: a frame the encoder has not taken yet is replaced, never queued.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from homie_video.sources.base import CameraSource, Frame, SourceUnavailable

log = logging.getLogger("homie.video")


class ReopeningSource:
    def __init__(self, source: CameraSource, retry_s: float = 1.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.source = source
        self.retry_s = retry_s
        self.clock = clock
        self.is_open = False
        self.open_attempts = 0
        self.failures: dict[str, int] = {}  # kind -> count, since the start
        self._logged: set[str] = set()  # kinds logged since the camera last worked
        self._next_try = 0.0

    @property
    def continuous(self) -> bool:
        return self.source.continuous

    def _failed(self, exc: SourceUnavailable) -> None:
        self.failures[exc.kind] = self.failures.get(exc.kind, 0) + 1
        if exc.kind not in self._logged:
            self._logged.add(exc.kind)
            log.warning("%s; retrying every %g s", exc, self.retry_s)
        self.is_open = False
        self._next_try = self.clock() + self.retry_s

    def read(self) -> Frame | None:
        """The source's newest frame; None while it is unavailable (SourceError still propagates)."""
        if not self.is_open:
            if self.clock() < self._next_try:
                return None
            self.open_attempts += 1
            try:
                self.source.open()
            except SourceUnavailable as exc:
                self._failed(exc)
                return None
            self.is_open = True
        try:
            frame = self.source.read()
        except SourceUnavailable as exc:
            self.source.close()
            self._failed(exc)
            return None
        if frame is not None and self._logged:  # it works again only once it delivers
            log.info("%s source delivers frames again", self.source.name)
            self._logged.clear()
        return frame

    def close(self) -> None:
        self.source.close()
        self.is_open = False


class LatestFrame:
    """One slot between capture and encoding; `replaced` counts frames the encoder never saw."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._frame: Frame | None = None
        self.replaced = 0

    def put(self, frame: Frame) -> None:
        with self._cond:
            if self._frame is not None:
                self.replaced += 1
            self._frame = frame
            self._cond.notify()

    def take(self, timeout: float) -> Frame | None:
        """The newest frame, waiting up to `timeout` s; None if none came."""
        with self._cond:
            if self._frame is None:
                self._cond.wait(timeout)
            frame, self._frame = self._frame, None
            return frame

    def wake(self) -> None:
        with self._cond:
            self._cond.notify_all()
