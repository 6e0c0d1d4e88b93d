"""The cockpit's input devices behind one seam: the sender loop never asks which it holds.

A device turns "now" into a `TeleopFrame` (`homie_drive.frame`); it is registered by name
in `INPUTS` and chosen with `homie-cockpit --input NAME [ARG]`. A new device is one
module and one row. A device that needs the wire itself (the expert reads the sim state)
has `attach(session, robot)`, called once the cockpit's session is open.
"""

from __future__ import annotations

from typing import Callable

from homie_common.profiles import RobotProfile
from homie_drive.frame import InputDevice, InputError, TeleopFrame, wall_ns_from_monotonic

__all__ = ["INPUTS", "InputDevice", "InputError", "TeleopFrame", "make_input", "wall_ns_from_monotonic"]


def _script(arg: str | None, profile: RobotProfile) -> InputDevice:
    from homie_drive.script import ScriptInput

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


def _web(arg: str | None, profile: RobotProfile) -> InputDevice:
    from homie_cockpit.inputs.web import BrowserInput

    return BrowserInput(profile)


def _expert(arg: str | None, profile: RobotProfile) -> InputDevice:
    from homie_cockpit.inputs.expert import ExpertInput

    if not arg:
        raise InputError("--input expert needs a TASK (pick-place or squat-pick; TASK:takeover to take the robot over)")
    return ExpertInput(arg, profile)


INPUTS: dict[str, Callable[[str | None, RobotProfile], InputDevice]] = {
    "script": _script,
    "keyboard": _keyboard,
    "exo": _exo,  # exoskeleton arms: `--input exo PORT[,PORT2]`
    "rig": _rig,  # exo + gloves + pedals: `--input rig FILE` (see homie_cockpit.devices.rig.config)
    "web": _web,  # the operator page's keyboard or gamepad: `--input web --web HOST:PORT`
    "expert": _expert,  # the task scenes' demonstrator: `--input expert TASK` (a simulated robot only)
}


def make_input(name: str, arg: str | None, profile: RobotProfile) -> InputDevice:
    try:
        factory = INPUTS[name]
    except KeyError:
        raise InputError(f"unknown input {name!r} (available: {', '.join(INPUTS)})") from None
    return factory(arg, profile)
