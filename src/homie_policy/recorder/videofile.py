"""Episode videos through PyAV (FFmpeg): H.264 by default, AV1 on request.

Why not OpenCV's writer: the only codec its wheels can write is MPEG-4 Part 2, about twice
the size of H.264 at the same look, and LeRobot's dataset tools refuse it. PyAV's wheels
carry libx264 and SVT-AV1, both of which LeRobot decodes. One keyframe a second keeps a
random access (a training sampler seeking to frame i) within `fps` decoded frames.

SVT-AV1, started by root, makes its own threads and the caller's SCHED_FIFO: a recorder
encoding an episode would then preempt the robot's control loop on the same machine. Every
thread that turned real-time is put back to the normal policy after each frame.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import av
import numpy as np


@dataclass(frozen=True)
class VideoCodec:
    encoder: str  # the FFmpeg encoder
    name: str  # the codec name a LeRobot info.json records
    options: dict[str, str]


CODECS = {
    "h264": VideoCodec("libx264", "h264", {"crf": "23", "preset": "veryfast"}),
    "av1": VideoCodec("libsvtav1", "av1", {"crf": "30", "preset": "10"}),
}
PIX_FMT = "yuv420p"
# SVT-AV1 prints a banner of its settings at every encoder start unless told to log errors only.
os.environ.setdefault("SVT_LOG", "1")


def codec(name: str) -> VideoCodec:
    if name not in CODECS:
        raise ValueError(f"unknown video codec {name!r} (known: {', '.join(CODECS)})")
    return CODECS[name]


def _realtime_threads() -> set[int]:
    """Thread ids of this process under a real-time scheduling policy."""
    out = set()
    for task in Path("/proc/self/task").iterdir():
        try:
            if os.sched_getscheduler(int(task.name)) in (os.SCHED_FIFO, os.SCHED_RR):
                out.add(int(task.name))
        except (OSError, ValueError):
            continue  # the thread ended meanwhile
    return out


def _demote_new_realtime_threads(before: set[int]) -> None:
    for tid in _realtime_threads() - before:
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            continue


def encode(frames: Iterable[np.ndarray], path: Path, fps: int, name: str = "h264") -> int:
    """Write BGR frames (all of one size) to `path`; returns how many were written."""
    c = codec(name)
    n = 0
    realtime_before = _realtime_threads()
    with av.open(str(path), mode="w", format="mp4") as container:
        stream = None
        for bgr in frames:
            if stream is None:
                h, w = bgr.shape[:2]
                stream = container.add_stream(c.encoder, rate=fps, options=c.options)
                stream.width, stream.height, stream.pix_fmt = w, h, PIX_FMT
                stream.codec_context.gop_size = max(1, int(fps))
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(bgr), format="bgr24")
            for packet in stream.encode(frame):
                container.mux(packet)
            _demote_new_realtime_threads(realtime_before)  # the encoder starts threads as it goes
            n += 1
        if stream is not None:
            for packet in stream.encode(None):
                container.mux(packet)
            _demote_new_realtime_threads(realtime_before)
    return n


def decode(path: Path) -> Iterator[np.ndarray]:
    """The BGR frames of a video file, in order."""
    with av.open(str(path)) as container:
        for frame in container.decode(video=0):
            yield frame.to_ndarray(format="bgr24")
