"""Which port, calibration and hand each real device uses: one TOML file for the rig.

    [exo]                       # optional: arms
    ports = ["/dev/serial/by-id/usb-FTDI_..."]   # one bus, or [left, right]
    baud = 1000000
    serial = "exo-1"            # calibration key where the adapter has no USB serial
    [gloves]                    # optional: hands
    left = "/dev/serial/by-id/usb-Espressif_...-left"
    right = "/dev/serial/by-id/usb-Espressif_...-right"
    hand = "dex3_1"             # a bundled hand profile, or a hand TOML path
    [pedals]                    # optional: loco
    port = "/dev/serial/by-id/usb-...pedals"
    [calibration]
    dir = "~/.config/homie/calibration"

A device left out is simply not part of the rig (its group is never sent).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from homie_cockpit.devices.boards.reader import DEFAULT_BAUD
from homie_cockpit.devices.dynamixel.port import usb_serial


class RigConfigError(ValueError):
    pass


@dataclass(frozen=True)
class ExoPorts:
    ports: tuple[str, ...]
    baud: int = 1_000_000
    serial: str | None = None


@dataclass(frozen=True)
class GlovePorts:
    left: str
    right: str
    hand: str = "dex3_1"
    baud: int = DEFAULT_BAUD
    left_serial: str | None = None
    right_serial: str | None = None


@dataclass(frozen=True)
class PedalPort:
    port: str
    baud: int = DEFAULT_BAUD
    serial: str | None = None


@dataclass(frozen=True)
class RigConfig:
    exo: ExoPorts | None = None
    gloves: GlovePorts | None = None
    pedals: PedalPort | None = None
    calibration_dir: str | None = None

    @classmethod
    def load(cls, path: str | Path) -> RigConfig:
        try:
            raw = tomllib.loads(Path(path).read_text())
        except (OSError, tomllib.TOMLDecodeError) as e:
            raise RigConfigError(f"rig config {path}: {e}") from None
        try:
            exo = raw.get("exo")
            gloves = raw.get("gloves")
            pedals = raw.get("pedals")
            cal = raw.get("calibration", {})
            return cls(
                exo=ExoPorts(tuple(exo["ports"]), int(exo.get("baud", 1_000_000)), exo.get("serial")) if exo else None,
                gloves=GlovePorts(gloves["left"], gloves["right"], gloves.get("hand", "dex3_1"),
                                  int(gloves.get("baud", DEFAULT_BAUD)), gloves.get("left_serial"),
                                  gloves.get("right_serial")) if gloves else None,
                pedals=PedalPort(pedals["port"], int(pedals.get("baud", DEFAULT_BAUD)), pedals.get("serial")) if pedals else None,
                calibration_dir=str(Path(cal["dir"]).expanduser()) if "dir" in cal else None,
            )
        except (KeyError, TypeError, ValueError) as e:
            raise RigConfigError(f"rig config {path}: missing or bad {e}") from None


def device_key(port: str, configured: str | None, what: str) -> str:
    """The calibration key of a device: the configured one, else its USB serial number."""
    key = configured or usb_serial(port)
    if not key:
        raise RigConfigError(f"{what} on {port} has no USB serial number (a pty?): set its serial in the rig config")
    return key
