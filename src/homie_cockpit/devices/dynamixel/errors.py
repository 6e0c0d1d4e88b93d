"""Exoskeleton errors, each saying what is wrong and where, so the operator can act on it."""

from __future__ import annotations


class ExoError(RuntimeError):
    """The exoskeleton cannot be read (or must not be engaged); the message says why."""


class BusLost(ExoError):
    """The bus's adapter is gone (unplugged, or its device node vanished)."""


class WrongBaud(ExoError):
    """No servo answers at the configured baud."""


class ServoSilent(ExoError):
    """Some servos on a bus do not answer while others do."""

    def __init__(self, port: str, ids: list[int], baud: int) -> None:
        self.port, self.ids, self.baud = port, list(ids), baud
        if len(ids) == 1:
            msg = f"servo ID {ids[0]} on bus {port} does not answer at {baud} baud (check its cable and ID)"
        else:
            msg = f"servos {', '.join(map(str, ids))} on bus {port} do not answer at {baud} baud (check their cables and IDs)"
        super().__init__(msg)


class CalibrationError(ExoError):
    """A calibration could not be solved, loaded or saved."""


class CalibrationMismatch(ExoError):
    """At start-up a joint disagrees with its stored calibration: refuse to engage."""

    def __init__(self, message: str, joints: list[str]) -> None:
        super().__init__(message)
        self.joints = joints
