"""The camera seam: what every source gives and what it may ask for.

Two failure kinds, because the service treats them differently: `SourceError` is a
mistake the operator must fix (unknown source, missing package), so the program stops;
`SourceUnavailable` is a camera that is not there right now (unplugged, busy), so the
service keeps trying to open it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import zenoh


@dataclass
class Frame:
    """One captured image, BGR uint8 (height, width, 3)."""

    image: np.ndarray
    t_capture_ns: int  # time.time_ns() when the image was taken
    t_source_ns: int | None = None  # where known, the wall clock of what the image shows (sim: the state's t_ns)


@dataclass
class SourceContext:
    """What a source may need from the service; sources take what they use."""

    robot: str
    camera: str
    width: int
    height: int
    fps: float
    session: zenoh.Session | None = None  # sources that listen to other processes (sim)


class SourceError(RuntimeError):
    """The source cannot work as configured; retrying will not help."""


class SourceUnavailable(RuntimeError):
    """The camera is not usable now; `kind` groups messages so each kind is logged once."""

    def __init__(self, message: str, kind: str = "unavailable") -> None:
        super().__init__(message)
        self.kind = kind


class CameraSource(Protocol):
    name: str
    # True: read() must run even when nobody watches (a driver queue that would go stale).
    continuous: bool

    def open(self) -> None:
        """Acquire the camera; raises SourceUnavailable (retried) or SourceError (fatal)."""

    def read(self) -> Frame | None:
        """The newest frame, or None when there is none yet; SourceUnavailable if the camera went away."""

    def close(self) -> None:
        """Release the camera; safe to call twice or after a failed open."""
