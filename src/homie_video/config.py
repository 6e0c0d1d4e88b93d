"""Typed configuration of the video service: the one place its defaults live; the command line is built from it."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from homie_cli.options import opt
from homie_common.keys import check_id

_SIZE = re.compile(r"^(\d+)x(\d+)$")


def parse_size(text: str) -> tuple[int, int]:
    """'640x480' -> (640, 480); a clear ValueError for anything else."""
    m = _SIZE.match(text.strip().lower())
    if not m:
        raise ValueError(f"--size must be WIDTHxHEIGHT, e.g. 640x480, got {text!r}")
    w, h = int(m.group(1)), int(m.group(2))
    if not (16 <= w <= 7680 and 16 <= h <= 4320):
        raise ValueError(f"--size {w}x{h} is out of range (16x16 .. 7680x4320)")
    return w, h


@dataclass
class VideoConfig:
    robot: str = field(default="g1a", metadata=opt("robot id", metavar="ID"))
    # a SOURCES name, optionally `name:arg` (v4l2:/dev/video0); the help lists the names
    source: str = field(default="pattern", metadata=opt("camera source NAME[:ARG]", metavar="NAME[:ARG]"))
    width: int = 640  # --size WIDTHxHEIGHT sets both
    height: int = 480
    fps: float = field(default=30.0, metadata=opt("capture rate", unit="Hz"))
    quality: int = field(default=80, metadata=opt("JPEG quality, 1..100"))
    camera: str = field(default="head", metadata=opt("camera id in the key homie/<robot>/video/<camera>"))
    retry_s: float = field(default=1.0, metadata=opt("a missing camera is tried again this often", flag="--retry", unit="s"))

    def __post_init__(self) -> None:
        check_id("robot", self.robot)
        check_id("camera", self.camera)
        if not 0 < self.fps <= 240:
            raise ValueError(f"--fps must be in (0, 240], got {self.fps:g}")
        if not 1 <= self.quality <= 100:
            raise ValueError(f"--quality must be in 1..100, got {self.quality}")
        if not self.retry_s > 0:
            raise ValueError(f"retry period must be positive, got {self.retry_s:g}")

    @property
    def size(self) -> tuple[int, int]:
        return self.width, self.height
