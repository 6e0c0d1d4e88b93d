"""Frames over Zenoh: the real homie-video process, the receiver helper, corrupt input."""

from __future__ import annotations

import json
import signal

import msgpack
import numpy as np
import pytest

from homie_common.keys import RobotKeys
from homie_common.session import ZenohOptions, open_session
from homie_video.publisher import FramePublisher
from homie_common.video import VideoReceiver, jpeg_size
from homie_common.stamp import decode_pattern_stamp
from homie_video.sources.pattern import PatternSource
from homie_common.frames import FrameMeta
from tests.video.helpers import jpeg, listening_session, video, wait_until

KEY = RobotKeys("g1a").video("head")


@pytest.fixture
def sessions(port):
    """Two sessions joined over loopback TCP, as two processes would be."""
    a = listening_session(port)
    b = open_session(ZenohOptions(connect=[f"tcp/127.0.0.1:{port}"]))
    try:
        yield a, b
    finally:
        b.close()
        a.close()


def test_publisher_knows_when_someone_watches_and_frames_arrive_intact(sessions):
    a, b = sessions
    pub = FramePublisher(a, KEY, "head", quality=80)
    try:
        assert not pub.watched
        rx = VideoReceiver(b, "g1a", "head")
        assert pub.wait_watched(5.0), "matching listener never fired"
        src = PatternSource(640, 480)
        sent = {}
        got = None
        for _ in range(200):
            frame = src.read()
            meta = pub.publish(frame)
            sent[meta.seq] = frame.t_capture_ns
            got = rx.wait_frame(0.05, newer_than=got) or got
            if rx.frames >= 5:
                break
        assert rx.frames >= 5 and rx.corrupt == 0
        f = rx.latest()
        assert f.t_capture_ns == sent[f.seq] and (f.width, f.height, f.camera) == (640, 480, "head")
        assert decode_pattern_stamp(f.image)[1] == f.t_capture_ns
        assert f.t_capture_ns <= f.meta.t_encode_start_ns <= f.meta.t_encoded_ns <= f.t_received_ns <= f.t_decoded_ns
        assert np.frombuffer(f.jpeg[:2], np.uint8).tolist() == [0xFF, 0xD8]  # the payload is the JPEG itself
        rx.close()
        assert wait_until(lambda: not pub.watched, 5.0), "publisher still thinks someone watches"
    finally:
        pub.close()


def test_corrupt_frames_are_counted_and_skipped(sessions):
    a, b = sessions
    rx = VideoReceiver(b, "g1a", "head")
    pub = a.declare_publisher(KEY)
    try:
        assert wait_until(lambda: pub.matching_status.matching, 5.0)
        good = np.zeros((48, 64, 3), np.uint8)
        meta = FrameMeta(0, 1, 64, 48, "head").to_bytes()
        bad = [
            (jpeg(good), None),  # no attachment
            (jpeg(good), b"\xc1\xc1"),  # attachment is not msgpack
            (jpeg(good), msgpack.packb({"seq": 1})),  # attachment lacks fields
            (b"not a jpeg at all", meta),
            (b"", meta),
            (jpeg(good)[:200], meta),  # truncated JPEG
            (jpeg(np.zeros((40, 64, 3), np.uint8)), meta),  # not the size it claims
        ]
        for i, (payload, att) in enumerate(bad, start=1):
            if att is None:
                pub.put(payload)
            else:
                pub.put(payload, attachment=att)
            assert wait_until(lambda n=i: rx.corrupt == n, 5.0), f"case {i}: corrupt={rx.corrupt}, last={rx.last_error}"
        assert rx.latest() is None and rx.frames == 0
        pub.put(jpeg(good), attachment=FrameMeta(9, 123, 64, 48, "head").to_bytes())
        f = rx.wait_frame(5.0)
        assert f is not None and (f.seq, f.t_capture_ns) == (9, 123) and rx.corrupt == len(bad)
        assert f.image.shape == (48, 64, 3)
    finally:
        pub.undeclare()
        rx.close()


def test_jpeg_size_reads_the_frame_header_without_decoding():
    for h, w in ((48, 64), (480, 640), (1, 3)):
        assert jpeg_size(jpeg(np.zeros((h, w, 3), np.uint8))) == (w, h)
    assert jpeg_size(b"") is None and jpeg_size(b"not a jpeg at all") is None
    assert jpeg_size(jpeg(np.zeros((48, 64, 3), np.uint8))[:20]) is None  # cut before the frame header
    assert jpeg_size(b"\xff\xd8\xff\xda\x00\x08" + bytes(8)) is None  # scan data before any frame header


def test_a_receiver_that_does_not_decode_still_refuses_what_is_not_a_jpeg_of_its_size(sessions):
    a, b = sessions
    rx = VideoReceiver(b, "g1a", "head", decode=False)
    pub = a.declare_publisher(KEY)
    try:
        assert wait_until(lambda: pub.matching_status.matching, 5.0)
        meta = FrameMeta(0, 1, 64, 48, "head").to_bytes()
        bad = [b"not a jpeg at all", b"", jpeg(np.zeros((40, 64, 3), np.uint8))]
        for i, payload in enumerate(bad, start=1):
            pub.put(payload, attachment=meta)
            assert wait_until(lambda n=i: rx.corrupt == n, 5.0), f"case {i}: corrupt={rx.corrupt}, last={rx.last_error}"
        good = jpeg(np.zeros((48, 64, 3), np.uint8))
        pub.put(good, attachment=FrameMeta(9, 123, 64, 48, "head").to_bytes())
        f = rx.wait_frame(5.0)
        assert f is not None and f.image is None and f.jpeg == good and rx.corrupt == len(bad)
    finally:
        pub.undeclare()
        rx.close()


@pytest.mark.e2e
def test_homie_video_pattern_process_delivers_stamped_frames(tmp_path, port):
    session = listening_session(port)
    frames = []
    rx = VideoReceiver(session, "g1a", "head", on_frame=frames.append)
    proc = video(tmp_path / "video.log", "--source", "pattern", "--fps", "30", "--json", str(tmp_path / "s.json"),
                 connect=[port])
    try:
        assert rx.wait_frame(20.0) is not None, proc.output()
        assert wait_until(lambda: len(frames) >= 60, 10.0), f"{len(frames)} frames:\n{proc.output()}"
        fps = rx.fps()
        proc.terminate_and_time(signal.SIGTERM)
    finally:
        rx.close()
        session.close()
        proc.stop()
    assert proc.p.returncode == 0, proc.log_path.read_text()  # stop time: bench/bench_reaction.py
    stamps = [decode_pattern_stamp(f.image) for f in frames]
    assert all(s is not None for s in stamps)
    assert all(s[1] == f.t_capture_ns for s, f in zip(stamps, frames))
    numbers = [s[0] for s in stamps]
    assert numbers == sorted(numbers) and len(set(numbers)) == len(numbers)
    assert [f.seq for f in frames] == sorted(f.seq for f in frames)
    # Rate and glass-to-glass latency are bench/bench_video.py's figures; here: frames flow, in order, on one clock.
    assert rx.corrupt == 0 and fps > 0, f"fps {fps:.1f}"
    assert all(f.latency_ns > 0 for f in frames)  # decoded after captured
    stats = json.loads((tmp_path / "s.json").read_text())
    assert stats["published"] >= len(frames) and stats["source"] == "pattern"


@pytest.mark.e2e
def test_nobody_watching_means_nothing_is_rendered_or_encoded(tmp_path, port):
    session = listening_session(port)
    stats_file = tmp_path / "s.json"
    proc = video(tmp_path / "video.log", "--source", "pattern", "--json", str(stats_file), connect=[port])
    try:
        assert wait_until(lambda: "publishing pattern" in proc.output(), 20.0), proc.output()
        assert not wait_until(lambda: proc.p.poll() is not None, 1.5)
        proc.terminate_and_time(signal.SIGINT)
    finally:
        session.close()
        proc.stop()
    stats = json.loads(stats_file.read_text())
    assert proc.p.returncode == 0  # stop time: bench/bench_reaction.py
    assert stats["captured"] == 0 and stats["published"] == 0, stats
