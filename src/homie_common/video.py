"""The consumer side: the newest decoded frame of one camera, for a web page or a policy.

`VideoReceiver` subscribes with RingChannel(1), so a slow consumer only ever sees the
newest frame, and decodes in its own thread, so the caller's loop never waits on JPEG.
A frame whose attachment or JPEG is bad is skipped and counted in `corrupt`; nothing a
publisher sends can raise in the caller. It lives in homie_common because the cockpit's
page, the recorder, π_auto and the probe all watch video, and none of them should need the
camera service's package.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import zenoh

from homie_common.keys import RobotKeys
from homie_common.rate import RateMeter
from homie_common.frames import FrameMeta

log = logging.getLogger("homie.video")


@dataclass(frozen=True)
class ReceivedFrame:
    jpeg: bytes  # the payload exactly as published (a browser can show it as it is)
    image: np.ndarray | None  # BGR uint8 (height, width, 3); None when the receiver does not decode
    seq: int
    t_capture_ns: int
    t_received_ns: int  # wall clock when the receive thread got the sample
    t_decoded_ns: int  # wall clock when decoding finished (== t_received_ns without decoding)
    width: int
    height: int
    camera: str
    meta: FrameMeta  # everything in the attachment, including the optional per-stage stamps

    @property
    def latency_ns(self) -> int:
        """Glass to glass on one clock: decoded here minus captured there."""
        return self.t_decoded_ns - self.t_capture_ns


SOF_MARKERS = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}  # frame headers


def jpeg_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a JPEG's frame header, without decoding; None if it has none.

    Walks the marker segments from the start of image to the first start-of-frame."""
    if len(data) < 4 or data[0] != 0xFF or data[1] != 0xD8:
        return None
    i = 2
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        length = int.from_bytes(data[i + 2:i + 4], "big")
        if marker in SOF_MARKERS:
            if i + 9 > len(data) or length < 7:
                return None
            return int.from_bytes(data[i + 7:i + 9], "big"), int.from_bytes(data[i + 5:i + 7], "big")
        if marker == 0xDA or length < 2:  # scan data before any frame header: not a JPEG we can size
            return None
        i += 2 + length
    return None


class VideoReceiver:
    def __init__(
        self, session: zenoh.Session, robot: str, camera: str = "head", *, decode: bool = True,
        on_frame: Callable[[ReceivedFrame], None] | None = None,
    ) -> None:
        """Start receiving `homie/<robot>/video/<camera>`; `on_frame` runs in the receive thread."""
        self.key = RobotKeys(robot).video(camera)
        self.decode = decode
        self.on_frame = on_frame
        self.frames = 0  # good frames
        self.corrupt = 0  # skipped: bad attachment, bad JPEG, or a JPEG that is not the size it claims
        self.missed = 0  # seq gaps: frames dropped between encoder and here (network, RingChannel)
        self.last_error: str | None = None
        self._lock = threading.Lock()
        self._latest: ReceivedFrame | None = None
        self._meter = RateMeter(window_s=2.0)
        self._last_seq: int | None = None
        self._new = threading.Condition(self._lock)
        self._sub = session.declare_subscriber(self.key, zenoh.handlers.RingChannel(1))
        self._thread = threading.Thread(target=self._run, name=f"video-rx-{camera}", daemon=True)
        self._thread.start()

    # ---- the receive thread ---------------------------------------------------------
    def _run(self) -> None:
        channel = self._sub.handler  # recv on the handler, so close() may undeclare meanwhile
        while True:
            try:
                sample = channel.recv()
            except zenoh.ZError:
                return  # undeclared or session closed: the channel ended
            try:
                frame = self._take(sample)
            except Exception as exc:  # whatever a publisher sent, the stream goes on
                log.exception("video frame handling failed")
                self._count_corrupt(f"handling failed: {exc}")
                continue
            if frame is not None and self.on_frame is not None:
                try:
                    self.on_frame(frame)
                except Exception:  # the consumer's bug, not a corrupt frame
                    log.exception("on_frame callback failed")

    def _count_corrupt(self, why: str) -> None:
        with self._lock:
            self.corrupt += 1
            self.last_error = why

    def _take(self, sample: zenoh.Sample) -> ReceivedFrame | None:
        """The decoded frame, or None after counting why it is corrupt."""
        t_rx = time.time_ns()
        att = sample.attachment
        if att is None:
            return self._count_corrupt("frame without attachment")
        try:
            meta = FrameMeta.from_bytes(att.to_bytes())
        except ValueError as exc:
            return self._count_corrupt(str(exc))
        jpeg = sample.payload.to_bytes()
        image = None
        if self.decode:
            image = cv2.imdecode(np.frombuffer(jpeg, dtype=np.uint8), cv2.IMREAD_COLOR) if jpeg else None
            size = None if image is None else (image.shape[1], image.shape[0])
        else:  # the pixels go on as they came (a web page decodes them): the header says the size
            size = jpeg_size(jpeg)
        if size is None:
            return self._count_corrupt(f"seq {meta.seq}: payload is not a JPEG ({len(jpeg)} bytes)")
        if size != (meta.width, meta.height):
            got = f"{size[0]}x{size[1]}"
            return self._count_corrupt(f"seq {meta.seq}: JPEG is {got}, attachment says {meta.width}x{meta.height}")
        t_dec = time.time_ns()
        frame = ReceivedFrame(
            jpeg, image, meta.seq, meta.t_capture_ns, t_rx, t_dec, meta.width, meta.height, meta.camera, meta,
        )
        with self._lock:
            if self._last_seq is not None and meta.seq > self._last_seq + 1:
                self.missed += meta.seq - self._last_seq - 1
            self._last_seq = meta.seq
            self.frames += 1
            self._meter.tick()
            self._latest = frame
            self._new.notify_all()
        return frame

    # ---- the caller's side ----------------------------------------------------------
    def latest(self) -> ReceivedFrame | None:
        """The newest good frame so far (None before the first); never blocks on decoding."""
        with self._lock:
            return self._latest

    def wait_frame(self, timeout: float, newer_than: ReceivedFrame | None = None) -> ReceivedFrame | None:
        """Block until there is a good frame other than `newer_than` (any, if None); None on timeout."""
        end = time.monotonic() + timeout
        with self._lock:
            while self._latest is None or self._latest is newer_than:
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self._new.wait(left)
            return self._latest

    def fps(self) -> float:
        """Good frames per second over the last 2 s."""
        with self._lock:
            return self._meter.rate()

    def close(self) -> None:
        try:
            self._sub.undeclare()
        except zenoh.ZError:
            pass  # the session closed first: the channel has ended anyway
        self._thread.join(1.0)
