"""Modes: idle until commanded, teleop while fed, hold after the watchdog, latched damping."""

import numpy as np

from homie_common.packet import ALL_VALID, CommandPacket, Flag
from homie_robot.intake import AcceptedCommand
from homie_robot.supervisor import Supervisor

MS = 1_000_000


def accepted(at_ns, flags=int(ALL_VALID)):
    p = CommandPacket(flags=flags, source_id=3)
    return AcceptedCommand(p, 0, at_ns, np.zeros(4), np.zeros(14), np.zeros(14), 0.0)


def test_idle_teleop_hold_sequence():
    s = Supervisor(watchdog_ns=100 * MS)
    assert s.update(None, 0) == "idle"
    cmd = accepted(1000 * MS)
    assert s.update(cmd, 1050 * MS) == "teleop"
    assert s.update(cmd, 1100 * MS) == "teleop"
    assert s.update(cmd, 1101 * MS) == "hold"
    assert s.watchdog_trips == 1 and "100 ms" in s.reason
    assert s.update(cmd, 1500 * MS) == "hold" and s.watchdog_trips == 1
    assert s.update(accepted(1600 * MS), 1601 * MS) == "teleop"


def test_source_auto_is_auto_mode():
    s = Supervisor(watchdog_ns=100 * MS)
    assert s.update(accepted(0, int(ALL_VALID | Flag.SOURCE_AUTO)), 1) == "auto"


def test_estop_latches_damping():
    s = Supervisor(watchdog_ns=100 * MS)
    assert s.update(accepted(0, int(ALL_VALID | Flag.ESTOP)), 1) == "damping"
    assert "ESTOP" in s.reason
    assert s.update(accepted(10 * MS), 11 * MS) == "damping"
    assert s.update(accepted(10 * MS), 900 * MS) == "damping"
