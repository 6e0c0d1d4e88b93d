"""Shared pieces of the video tests: a listening session and the real homie-video process."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from homie_common.session import ZenohOptions, open_session
from tests.e2e.procs import Proc, console_script
from tests.timing import scaled


def listening_session(port: int):
    """The test's own session; homie-video connects to it, as a cockpit PC would be connected to."""
    return open_session(ZenohOptions(listen=[f"tcp/127.0.0.1:{port}"]))


def video(log: Path, *args: str, connect: list[int]) -> Proc:
    ends = [a for p in connect for a in ("--connect", f"tcp/127.0.0.1:{p}")]
    return Proc([console_script("homie-video"), *ends, *args], log)


def jpeg(image: np.ndarray, quality: int = 80) -> bytes:
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return buf.tobytes()


def wait_until(cond, timeout: float, step: float = 0.01) -> bool:
    """True once `cond()` holds; False if it still does not after scaled `timeout`."""
    end = time.monotonic() + scaled(timeout)
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(step)
    return bool(cond())
