"""Pedal calibration: feet off (rest), then all three pedals pressed fully, stored per box.

The travel is short (about 600 counts), so a pedal that moved less than `min_travel`
counts is refused by name: a pot slipped on its shaft, or a pedal not pressed.
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from homie_cockpit.devices.pedals.mapping import PEDAL_NAMES, PedalCalibration
from homie_cockpit.devices.stored import device_file, load_json, save_json

FORMAT = "homie-pedal-calibration"
VERSION = 1
POSES = (("rest", "feet off all three pedals"), ("full", "all three pedals pressed fully down"))


class PedalCalibrationError(RuntimeError):
    pass


def solve(rest: np.ndarray, full: np.ndarray, min_travel: float = 200.0) -> PedalCalibration:
    short = [f"{PEDAL_NAMES[i]} ({abs(full[i] - rest[i]):.0f})" for i in range(3) if abs(full[i] - rest[i]) < min_travel]
    if short:
        raise PedalCalibrationError(f"these pedals moved less than {min_travel:g} counts: {', '.join(short)}")
    return PedalCalibration(tuple(float(x) for x in rest), tuple(float(x) for x in full))


def calibration_path(serial: str, directory: str | Path | None = None) -> Path:
    return device_file("pedals", serial, directory)


def save(cal: PedalCalibration, serial: str, path: Path) -> Path:
    doc = {"format": FORMAT, "version": VERSION, "serial": serial,
           "created": datetime.now(UTC).isoformat(timespec="seconds"),
           "pedals": [{"name": n, "rest": r, "full": f} for n, r, f in zip(PEDAL_NAMES, cal.rest, cal.full)]}
    return save_json(path, doc)


def load(path: str | Path) -> PedalCalibration:
    d = load_json(path, PedalCalibrationError, "pedal calibration (run `homie-cockpit calibrate pedals`)")
    if d.get("format") != FORMAT or d.get("version") != VERSION:
        raise PedalCalibrationError(f"{path}: not a v{VERSION} pedal calibration")
    try:
        pedals = {p["name"]: p for p in d["pedals"]}
        return PedalCalibration(tuple(float(pedals[n]["rest"]) for n in PEDAL_NAMES),
                                tuple(float(pedals[n]["full"]) for n in PEDAL_NAMES))
    except (KeyError, TypeError, ValueError) as e:
        raise PedalCalibrationError(f"{path}: malformed ({e})") from None
