"""`--teleop.type=homie`: which of homie's cockpit inputs, by its registry name."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.teleoperators.config import TeleoperatorConfig


@TeleoperatorConfig.register_subclass("homie")
@dataclass(kw_only=True)
class HomieTeleopConfig(TeleoperatorConfig):
    input: str = "script"  # a homie input (homie_cockpit.inputs.INPUTS): script, keyboard, exo, rig
    arg: str | None = "wave"  # its argument: a script file or shipped name, a port, a rig config
    profile: str = "g1"
