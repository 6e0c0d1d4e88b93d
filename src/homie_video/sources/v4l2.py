"""A USB/V4L2 camera through OpenCV's VideoCapture.

A camera that is missing or goes away raises `SourceUnavailable` naming the device, so
the service keeps retrying instead of crashing: cameras get unplugged and replugged.
The driver queue is kept at one buffer and read continuously, so a frame is never older
than one period.
"""

from __future__ import annotations

import logging
import os
import re
import time

import cv2

from homie_video.sources.base import Frame, SourceUnavailable

log = logging.getLogger("homie.video")
_INDEX = re.compile(r"^/dev/video(\d+)$")


def _quiet_opencv() -> None:
    """OpenCV prints its own warnings for a missing camera; ours say more, once."""
    try:
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    except AttributeError:  # builds without the logging module
        pass


class V4l2Source:
    name = "v4l2"
    continuous = True

    def __init__(self, device: str, width: int, height: int, fps: float, *, api: int = cv2.CAP_V4L2) -> None:
        # `api` is a seam for tests: CAP_FFMPEG with a video file stands in for a camera.
        self.device = device
        self.width, self.height, self.fps = width, height, fps
        self.api = api
        self._cap: cv2.VideoCapture | None = None

    def _target(self) -> str | int:
        """OpenCV's V4L2 backend opens by index; /dev/videoN (or a link to it) becomes N."""
        if self.api != cv2.CAP_V4L2:
            return self.device
        m = _INDEX.match(os.path.realpath(self.device))
        return int(m.group(1)) if m else self.device

    def open(self) -> None:
        self.close()
        if not os.path.exists(self.device):
            raise SourceUnavailable(f"camera {self.device}: no such device (unplugged?)", kind="missing")
        _quiet_opencv()
        cap = cv2.VideoCapture(self._target(), self.api)
        if not cap.isOpened():
            cap.release()
            why = "busy, no permission, or not a capture device"
            raise SourceUnavailable(f"camera {self.device}: cannot open it ({why})", kind="open_failed")
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
        cap.set(cv2.CAP_PROP_FPS, self.fps)
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        got = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        if got != (self.width, self.height) and all(got):
            want = f"{self.width}x{self.height}"
            log.warning("camera %s delivers %dx%d, not %s; frames go out at its size", self.device, *got, want)
        self._cap = cap

    def read(self) -> Frame | None:
        if self._cap is None:
            raise SourceUnavailable(f"camera {self.device}: not open", kind="not_open")
        ok, image = self._cap.read()
        t_ns = time.time_ns()
        if not ok or image is None:
            self.close()
            raise SourceUnavailable(f"camera {self.device}: read failed (unplugged?)", kind="read_failed")
        if image.ndim == 2:
            image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        return Frame(image, t_ns)

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None
