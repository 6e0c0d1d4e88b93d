"""JPEG encoding and the frame publisher, which knows whether anyone is watching.

The payload is the JPEG alone and the metadata rides in the attachment (homie_common.frames), so a
browser can show the payload as it is. The publisher uses the VIDEO QoS (DATA_LOW,
DROP): under congestion a frame is dropped, commands are never held up behind it. Its
matching listener tells the service when nobody subscribes, and then nothing is encoded.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field

import cv2
import numpy as np
import zenoh

from homie_common import qos
from homie_video.sources.base import Frame
from homie_common.frames import FrameMeta


class EncodeError(RuntimeError):
    pass


def encode_jpeg(image: np.ndarray, quality: int) -> bytes:
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise EncodeError(f"cv2.imencode failed for an image of shape {image.shape}")
    return buf.tobytes()


@dataclass
class PublisherStats:
    published: int = 0
    bytes: int = 0
    encode_ns: deque = field(default_factory=lambda: deque(maxlen=10_000))  # the latest ones, for percentiles


class FramePublisher:
    def __init__(self, session: zenoh.Session, key: str, camera: str, quality: int) -> None:
        self.camera = camera
        self.quality = quality
        self.stats = PublisherStats()
        self._seq = 0
        self._pub = qos.VIDEO.publisher(session, key)
        self._watched = threading.Event()
        # Declared before reading the status, so a subscriber appearing in between is not missed.
        self._listener = self._pub.declare_matching_listener(self._on_matching)
        if self._pub.matching_status.matching:
            self._watched.set()

    def _on_matching(self, status: zenoh.MatchingStatus) -> None:
        (self._watched.set if status.matching else self._watched.clear)()

    @property
    def watched(self) -> bool:
        """True while at least one subscriber matches the key."""
        return self._watched.is_set()

    def wait_watched(self, timeout: float) -> bool:
        return self._watched.wait(timeout)

    def publish(self, frame: Frame) -> FrameMeta:
        """Encode and put one frame; returns the metadata it was sent with."""
        t0 = time.time_ns()
        jpeg = encode_jpeg(frame.image, self.quality)
        t1 = time.time_ns()
        h, w = frame.image.shape[:2]
        meta = FrameMeta(self._seq, frame.t_capture_ns, w, h, self.camera, t0, t1, frame.t_source_ns)
        self._pub.put(jpeg, attachment=meta.to_bytes())
        self._seq += 1
        s = self.stats
        s.published += 1
        s.bytes += len(jpeg)
        s.encode_ns.append(t1 - t0)
        return meta

    def close(self) -> None:
        for entity in (self._listener, self._pub):
            try:
                entity.undeclare()
            except zenoh.ZError:
                pass  # already gone with its session
