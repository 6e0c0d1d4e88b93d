"""Input devices behind one seam: the sender loop never asks which device it holds.

A device turns "now" into a `TeleopFrame`; it is registered by name in `INPUTS` and
chosen with `homie-cockpit --input NAME [ARG]`. A new device is one module and one row.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from homie_common.profiles import RobotProfile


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


def _script(arg: str | None, profile: RobotProfile) -> InputDevice:
    from homie_cockpit.inputs.script import ScriptInput

    if not arg:
        raise InputError("--input script needs a FILE")
    return ScriptInput.load(arg, profile)


def _keyboard(arg: str | None, profile: RobotProfile) -> InputDevice:
    from homie_cockpit.inputs.keyboard import KeyboardInput

    return KeyboardInput(profile)


def _exo(arg: str | None, profile: RobotProfile) -> InputDevice:
    from homie_cockpit.devices.dynamixel.input import make_exo_input

    return make_exo_input(arg, profile)


def _rig(arg: str | None, profile: RobotProfile) -> InputDevice:
    from homie_cockpit.devices.rig.build import from_config
    from homie_cockpit.devices.rig.config import RigConfig, RigConfigError

    if not arg:
        raise InputError("--input rig needs the rig config FILE (ports and calibrations of exo, gloves, pedals)")
    try:
        return from_config(RigConfig.load(arg), profile)
    except RigConfigError as e:
        raise InputError(str(e)) from None


INPUTS: dict[str, Callable[[str | None, RobotProfile], InputDevice]] = {
    "script": _script,
    "keyboard": _keyboard,
    "exo": _exo,  # exoskeleton arms: `--input exo PORT[,PORT2]`
    "rig": _rig,  # exo + gloves + pedals: `--input rig FILE` (see homie_cockpit.devices.rig.config)
}


def make_input(name: str, arg: str | None, profile: RobotProfile) -> InputDevice:
    try:
        factory = INPUTS[name]
    except KeyError:
        raise InputError(f"unknown input {name!r} (available: {', '.join(INPUTS)})") from None
    return factory(arg, profile)
