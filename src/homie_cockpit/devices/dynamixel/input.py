"""The exoskeleton behind the cockpit's `InputDevice` seam (arms only).

Ready to be one row in `homie_cockpit.inputs.INPUTS` (`"exo": make_exo_input`), so
`homie-cockpit --input exo PORT[,PORT2]` drives the arms. A reading that is not valid
(a bus lost, a servo silent, data stale) sends the arms with their VALID bit clear, so
the robot holds its own targets instead of following stale angles.
"""

from __future__ import annotations

import os

from homie_cockpit.devices.dynamixel import calibration as cal
from homie_cockpit.devices.dynamixel.errors import ExoError
from homie_cockpit.devices.dynamixel.exo import ExoArms, ExoConfig
from homie_drive.frame import InputError, TeleopFrame, wall_ns_from_monotonic

from homie_common.profiles import RobotProfile

ENV_BAUD = "HOMIE_EXO_BAUD"  # e.g. 4000000; default 1 Mbps
ENV_SERIAL = "HOMIE_EXO_SERIAL"  # the calibration key where the adapter has no USB serial (a pty)


class ExoInput:
    name = "exo"

    def __init__(self, arms: ExoArms) -> None:
        self.arms = arms

    def start(self) -> None:
        try:
            self.arms.start()
        except ExoError as e:
            raise InputError(f"exoskeleton: {e}") from None

    def read(self, t: float) -> TeleopFrame | None:
        r = self.arms.read()
        if r is None or not r.valid:
            return TeleopFrame()
        return TeleopFrame(arms=r.q.copy(), t_sample_ns=wall_ns_from_monotonic(r.t))

    def close(self) -> None:
        self.arms.close()


def make_exo_input(arg: str | None, profile: RobotProfile) -> ExoInput:
    """`PORT` (one bus) or `LEFT,RIGHT` (one per arm), with the stored calibration of that device."""
    if not arg:
        raise InputError("--input exo needs the U2D2 device: PORT, or LEFT_PORT,RIGHT_PORT")
    ports = arg.split(",")
    baud = int(os.environ.get(ENV_BAUD, "1000000"))
    serial = os.environ.get(ENV_SERIAL)
    if len(ports) == 1:
        config = ExoConfig.one_bus(ports[0], baud=baud, serial=serial)
    elif len(ports) == 2:
        config = ExoConfig.two_buses(ports[0], ports[1], baud=baud, serial=serial)
    else:
        raise InputError(f"--input exo takes one or two ports, got {len(ports)}")
    try:
        angles = cal.load_for(ExoArms(config)).angle_map()
    except ExoError as e:
        raise InputError(f"exoskeleton: {e}") from None
    return ExoInput(ExoArms(config, angles))
