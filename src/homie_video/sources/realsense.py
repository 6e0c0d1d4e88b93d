"""An Intel RealSense colour stream (the G1's D435/D455 head camera) through pyrealsense2.

pyrealsense2 is optional and imported only when this source is chosen; without it the
error says what to install. A camera that is absent or stops delivering is
`SourceUnavailable`, so the service retries it like any other camera.
"""

from __future__ import annotations

import time

import numpy as np

from homie_video.sources.base import Frame, SourceError, SourceUnavailable

FRAME_TIMEOUT_MS = 1000


def _import_rs():
    try:
        import pyrealsense2 as rs
    except ImportError:
        raise SourceError("the realsense source needs pyrealsense2: pip install pyrealsense2") from None
    return rs


class RealSenseSource:
    name = "realsense"
    continuous = True

    def __init__(self, width: int, height: int, fps: float, *, serial: str | None = None) -> None:
        self.rs = _import_rs()
        self.width, self.height, self.fps = width, height, round(fps)
        self.serial = serial
        self._pipe = None
        self._what = f"realsense {serial}" if serial else "realsense camera"

    def open(self) -> None:
        self.close()
        rs = self.rs
        cfg = rs.config()
        if self.serial:
            cfg.enable_device(self.serial)
        cfg.enable_stream(rs.stream.color, self.width, self.height, rs.format.bgr8, self.fps)
        pipe = rs.pipeline()
        try:
            pipe.start(cfg)
        except RuntimeError as exc:  # "No device connected", or an unsupported mode
            raise SourceUnavailable(
                f"{self._what}: cannot start {self.width}x{self.height}@{self.fps} colour: {exc}", kind="open_failed"
            ) from None
        self._pipe = pipe

    def read(self) -> Frame | None:
        if self._pipe is None:
            raise SourceUnavailable(f"{self._what}: not open", kind="not_open")
        try:
            frames = self._pipe.wait_for_frames(FRAME_TIMEOUT_MS)
        except RuntimeError as exc:
            self.close()
            raise SourceUnavailable(
                f"{self._what}: no frame within {FRAME_TIMEOUT_MS} ms ({exc})", kind="read_failed"
            ) from None
        t_ns = time.time_ns()
        color = frames.get_color_frame()
        if not color:
            return None
        return Frame(np.asanyarray(color.get_data()).copy(), t_ns)

    def close(self) -> None:
        pipe, self._pipe = self._pipe, None
        if pipe is not None:
            try:
                pipe.stop()
            except RuntimeError:
                pass
