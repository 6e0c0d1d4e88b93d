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
from tests.timing import scaled, wait_until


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
        self.number: dict[int, int] = {}  # t_capture_ns -> which read it was

    def open(self) -> None:
        pass

    def read(self) -> Frame:
        self.reads += 1
        frame = Frame(np.full((48, 64, 3), self.reads % 256, np.uint8), time.time_ns())
        self.number[frame.t_capture_ns] = self.reads
        return frame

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
    t = threading.Thread(target=service.run, daemon=True)  # daemon: a stuck service cannot block pytest's exit
    t.start()
    time.sleep(seconds)
    service.shutdown.set()
    t.join(scaled(3.0))
    assert not t.is_alive()


def test_a_slow_encoder_skips_frames_instead_of_queueing_them(session):
    cfg = VideoConfig(fps=50.0, width=64, height=48)
    camera = CountingCamera(continuous=True)
    service = VideoService(cfg, camera, session, ShutdownSignal(), status_every_s=60)
    handed = []  # (reads when the encoder started on a frame, which read that frame was)
    real_publish = service.publisher.publish

    def slow_publish(frame):
        start = camera.reads
        handed.append((start, camera.number[frame.t_capture_ns]))
        # A slow encoder, slow in captures rather than seconds: three frames come in meanwhile.
        wait_until(lambda: camera.reads >= start + 3 or service.shutdown.is_set(), 5.0)
        return real_publish(frame)

    service.publisher.publish = slow_publish
    rx = VideoReceiver(session, cfg.robot, cfg.camera)
    t = threading.Thread(target=service.run, daemon=True)
    try:
        assert service.publisher.wait_watched(scaled(5.0))
        t.start()
        assert wait_until(lambda: len(handed) >= 6, 10.0), handed
    finally:
        service.shutdown.set()
        t.join(scaled(3.0))
        rx.close()
    assert not t.is_alive()
    s = service.summary()
    assert s["replaced_before_encoding"] > s["published"] > 1, s
    # The next frame is one captured while the encoder was busy (reads start+1..start+3 had been put):
    # the newest, not the next in a queue. Counts of reads, no clock; the rate is bench/bench_video.py's.
    for (start, _), (_, number) in zip(handed, handed[1:]):
        assert number >= start + 2, f"the encoder got read {number}, queued from before read {start + 2}"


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
    assert continuous.reads > 0 and s["published"] == 0 and s["skipped_unwatched"] > 0  # a camera is drained


class LateCamera(CountingCamera):
    """An on-demand source whose news comes just after each tick: every other read has nothing."""

    def read(self) -> Frame | None:
        self.reads += 1
        return None if self.reads % 2 else Frame(np.zeros((48, 64, 3), np.uint8), time.time_ns())


def test_an_on_demand_source_is_asked_again_before_the_tick_is_lost(session):
    cfg = VideoConfig(fps=10.0, width=64, height=48)
    camera = LateCamera(continuous=False)
    service = VideoService(cfg, camera, session, ShutdownSignal(), status_every_s=60)
    rx = VideoReceiver(session, cfg.robot, cfg.camera)
    try:
        assert service.publisher.wait_watched(scaled(5.0))
        t = threading.Thread(target=service.run, daemon=True)
        t.start()
        assert wait_until(lambda: service.stats.captured >= 5, 10.0)
    finally:
        service.shutdown.set()
        t.join(scaled(3.0))
        rx.close()
    s = service.summary()
    # Asked once a tick, half the ticks would be empty; asked again 2 ms later, almost none are.
    assert s["empty_reads"] * 4 < s["captured"], s
