"""A missing or vanishing camera: a clear error naming it, a retry every period, no crash."""

from __future__ import annotations

import json
import logging
import signal

import cv2
import numpy as np
import pytest

from homie_video.capture import ReopeningSource
from homie_video.sources import SourceUnavailable
from homie_video.sources.base import Frame
from homie_video.sources.v4l2 import V4l2Source
from tests.video.helpers import video, wait_until

MISSING = "/dev/video97"


def test_missing_device_names_it():
    src = V4l2Source(MISSING, 640, 480, 30)
    with pytest.raises(SourceUnavailable, match=f"camera {MISSING}: no such device") as info:
        src.open()
    assert info.value.kind == "missing"
    src.close()
    src.close()  # twice is fine


def test_a_file_that_is_not_a_camera_cannot_be_opened():
    with pytest.raises(SourceUnavailable, match="camera /dev/null: cannot open it") as info:
        V4l2Source("/dev/null", 640, 480, 30).open()
    assert info.value.kind == "open_failed"


def test_frames_then_unplug(tmp_path):
    """A video file read through the same class (FFmpeg instead of V4L2) stands in for a camera."""
    path = tmp_path / "cam.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30, (320, 240))
    for i in range(5):
        w.write(np.full((240, 320, 3), 40 * i, np.uint8))
    w.release()
    src = V4l2Source(str(path), 320, 240, 30, api=cv2.CAP_FFMPEG)
    src.open()
    frames = [src.read() for _ in range(5)]
    assert all(f.image.shape == (240, 320, 3) for f in frames)
    with pytest.raises(SourceUnavailable, match="read failed") as info:
        src.read()  # end of the file: as if the camera was pulled out
    assert info.value.kind == "read_failed"


class FlakyCamera:
    """Missing for the first `missing` opens, then gives `frames` frames, then is unplugged."""

    name = "flaky"
    continuous = True

    def __init__(self, missing: int, frames: int) -> None:
        self.missing, self.frames = missing, frames
        self.opens = self.closes = 0

    def open(self) -> None:
        self.opens += 1
        if self.opens <= self.missing:
            raise SourceUnavailable("camera /dev/flaky: no such device", kind="missing")

    def read(self) -> Frame:
        if self.frames == 0:
            raise SourceUnavailable("camera /dev/flaky: read failed", kind="read_failed")
        self.frames -= 1
        return Frame(np.zeros((4, 4, 3), np.uint8), 0)

    def close(self) -> None:
        self.closes += 1


def test_reopening_retries_once_per_period_and_logs_each_kind_once(caplog):
    now = [0.0]
    cam = FlakyCamera(missing=3, frames=2)
    src = ReopeningSource(cam, retry_s=1.0, clock=lambda: now[0])
    caplog.set_level(logging.INFO, logger="homie.video")
    got = []
    for _ in range(60):  # 6 s in 0.1 s ticks
        got.append(src.read())
        now[0] += 0.1
    # Opens at t = 0, 1, 2 fail; t = 3 works, two frames, then read fails; reopened at t = 4.
    assert cam.opens >= 5 and cam.opens <= 7
    assert sum(f is not None for f in got) == 2
    assert src.failures["missing"] == 3 and src.failures["read_failed"] >= 1
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert sum("no such device" in m for m in warnings) == 1
    assert any("delivers frames again" in r.getMessage() for r in caplog.records)


def test_service_with_a_missing_camera_keeps_retrying_and_stops_on_sigterm(tmp_path, port):
    log = tmp_path / "video.log"
    proc = video(log, "--source", f"v4l2:{MISSING}", "--retry", "0.2", "--json", str(tmp_path / "s.json"),
                 connect=[port])
    try:
        assert wait_until(lambda: "no such device" in proc.output() or proc.p.poll() is not None, 20)
        assert wait_until(lambda: proc.p.poll() is not None, 1.5) is False, proc.output()  # still running, retrying
        proc.terminate_and_time(signal.SIGTERM)  # exits, while retrying; how fast: bench/bench_reaction.py
    finally:
        proc.stop()
    out = proc.log_path.read_text()
    assert proc.p.returncode == 0, out
    assert out.count(f"camera {MISSING}: no such device (unplugged?); retrying every 0.2 s") == 1, out
    stats = json.loads((tmp_path / "s.json").read_text())
    assert stats["open_attempts"] >= 5 and stats["source_failures"]["missing"] == stats["open_attempts"]
