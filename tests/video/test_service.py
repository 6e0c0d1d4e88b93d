"""The service's two loops: newest frame only, and no work for nobody."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from homie_common.session import ShutdownSignal, ZenohOptions, open_session
from homie_video.capture import LatestFrame
from homie_video.config import VideoConfig
from homie_common.video import VideoReceiver
from homie_video.service import VideoService
from homie_video.sources.base import Frame


def test_mailbox_keeps_only_the_newest():
    box = LatestFrame()
    for i in range(3):
        box.put(Frame(np.zeros((1, 1, 3), np.uint8), i))
    assert box.take(0.0).t_capture_ns == 2 and box.replaced == 2
    assert box.take(0.01) is None


class CountingCamera:
    name = "counting"

    def __init__(self, continuous: bool) -> None:
        self.continuous = continuous
        self.reads = 0

    def open(self) -> None:
        pass

    def read(self) -> Frame:
        self.reads += 1
        return Frame(np.full((48, 64, 3), self.reads % 256, np.uint8), time.time_ns())

    def close(self) -> None:
        pass


@pytest.fixture
def session():
    s = open_session(ZenohOptions())
    try:
        yield s
    finally:
        s.close()


def run_for(service: VideoService, seconds: float) -> None:
    t = threading.Thread(target=service.run)
    t.start()
    time.sleep(seconds)
    service.shutdown.set()
    t.join(3.0)
    assert not t.is_alive()


def test_a_slow_encoder_skips_frames_instead_of_queueing_them(session):
    cfg = VideoConfig(fps=50.0, width=64, height=48)
    service = VideoService(cfg, CountingCamera(continuous=True), session, ShutdownSignal(), status_every_s=60)
    ages = []
    real_publish = service.publisher.publish

    def slow_publish(frame):
        ages.append(time.time_ns() - frame.t_capture_ns)
        time.sleep(0.1)  # five capture periods
        return real_publish(frame)

    service.publisher.publish = slow_publish
    rx = VideoReceiver(session, cfg.robot, cfg.camera)
    try:
        assert service.publisher.wait_watched(5.0)
        run_for(service, 1.5)
    finally:
        rx.close()
    s = service.summary()
    assert s["captured"] > 50 and s["replaced_before_encoding"] > 3 * s["published"] > 0, s
    assert max(ages) < 0.05e9, "the encoder got a frame older than a few capture periods"


def test_nobody_watching(session):
    cfg = VideoConfig(fps=50.0, width=64, height=48)
    on_demand, continuous = CountingCamera(False), CountingCamera(True)
    a = VideoService(cfg, on_demand, session, ShutdownSignal(), status_every_s=60)
    run_for(a, 0.5)
    assert on_demand.reads == 0  # a renderer or generator is not run for nobody
    cfg_b = VideoConfig(fps=50.0, width=64, height=48, camera="wrist")
    b = VideoService(cfg_b, continuous, session, ShutdownSignal(), status_every_s=60)
    run_for(b, 0.5)
    s = b.summary()
    assert continuous.reads > 10 and s["published"] == 0 and s["skipped_unwatched"] > 0  # a camera is drained
