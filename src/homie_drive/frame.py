"""The frame and input interface: what anything that drives a robot produces each tick.

A device, a script or a policy turns "now" into a `TeleopFrame`; the driver's sender loop
never asks which one it holds. The cockpit registers its devices behind this seam
(`homie_cockpit.inputs`), and π_auto implements it with a network.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass
class TeleopFrame:
    """What the operator commands right now; a group left None is not sent (VALID clear)."""

    loco: np.ndarray | None = None  # vx, vy, yaw_rate, height
    arms: np.ndarray | None = None  # 14 rad, G1 arm order
    hands: np.ndarray | None = None  # 14 rad, packet hand order
    waist_yaw: float | None = None
    estop: bool = False
    # Wall clock (ns) of the device reading behind this frame, where the device knows it
    # (a reader thread's sample); None: the cockpit takes the time it called read().
    t_sample_ns: int | None = None


def wall_ns_from_monotonic(t_mono: float) -> int:
    """A reader thread's time.monotonic() stamp on the wall clock that packets carry."""
    return time.time_ns() - int((time.monotonic() - t_mono) * 1e9)


class InputDevice(Protocol):
    name: str

    def start(self) -> None: ...

    def read(self, t: float) -> TeleopFrame | None:
        """The frame at `t` seconds since sending began; None once the input has ended."""

    def close(self) -> None: ...


class InputError(RuntimeError):
    """An input device cannot start; the message says which and why."""
