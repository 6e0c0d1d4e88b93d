"""The RealSense source: optional package, and its calls against a fake pyrealsense2."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from homie_video.sources import SourceContext, SourceError, SourceUnavailable, make_source

CTX = SourceContext(robot="g1a", camera="head", width=64, height=48, fps=30.0)


def fake_rs(*, connected: bool = True, frames: int = 3) -> types.ModuleType:
    """Just the pyrealsense2 calls the source makes, with the SDK's error behaviour (RuntimeError)."""
    rs = types.ModuleType("pyrealsense2")
    rs.stream = types.SimpleNamespace(color="color")
    rs.format = types.SimpleNamespace(bgr8="bgr8")
    rs.calls = []

    class config:
        def enable_device(self, serial):
            rs.calls.append(("device", serial))

        def enable_stream(self, stream, w, h, fmt, fps):
            rs.calls.append(("stream", stream, w, h, fmt, fps))
            self.size = (w, h)

    class ColorFrame:
        def __init__(self, data):
            self.data = data

        def __bool__(self):
            return True

        def get_data(self):
            return memoryview(self.data)

    class pipeline:
        left = frames

        def start(self, cfg):
            if not connected:
                raise RuntimeError("No device connected")
            self.size = cfg.size

        def wait_for_frames(self, timeout_ms):
            if pipeline.left == 0:
                raise RuntimeError(f"Frame didn't arrive within {timeout_ms}")
            pipeline.left -= 1
            w, h = self.size
            data = np.full((h, w, 3), pipeline.left, np.uint8)
            return types.SimpleNamespace(get_color_frame=lambda: ColorFrame(data))

        def stop(self):
            rs.calls.append(("stop",))

    rs.config, rs.pipeline = config, pipeline
    return rs


def test_without_pyrealsense2_the_error_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # None in sys.modules: "not installed"
    with pytest.raises(SourceError, match="pip install pyrealsense2"):
        make_source("realsense", CTX)


def test_frames_then_camera_stops(monkeypatch):
    rs = fake_rs(frames=2)
    monkeypatch.setitem(sys.modules, "pyrealsense2", rs)
    src = make_source("realsense:123456", CTX)
    src.open()
    assert ("device", "123456") in rs.calls and ("stream", "color", 64, 48, "bgr8", 30) in rs.calls
    a, b = src.read(), src.read()
    assert a.image.shape == (48, 64, 3) and a.image[0, 0, 0] == 1 and b.image[0, 0, 0] == 0
    with pytest.raises(SourceUnavailable, match="realsense 123456: no frame within") as info:
        src.read()
    assert info.value.kind == "read_failed" and ("stop",) in rs.calls


def test_no_camera_is_retried_not_fatal(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyrealsense2", fake_rs(connected=False))
    src = make_source("realsense", CTX)
    with pytest.raises(SourceUnavailable, match="realsense camera: cannot start 64x48@30 colour: No device connected"):
        src.open()
    src.close()
