"""The exoskeleton as a cockpit input: calibrated arms, or none while the reading is invalid."""

from __future__ import annotations

import time

import numpy as np
import pytest

from homie_cockpit.devices.dynamixel import calibration as cal
from homie_cockpit.devices.dynamixel.angles import JOINT_NAMES
from homie_cockpit.devices.dynamixel.emulator import EmulatorConfig
from homie_cockpit.devices.dynamixel.input import make_exo_input
from homie_cockpit.devices.dynamixel.motion import HornModel, hold, through_horns
from homie_drive.frame import InputError
from tests.timing import wait_until


def test_exo_input_sends_calibrated_arms_and_drops_them_when_invalid(make_emulator, monkeypatch, tmp_path, g1):
    horns = HornModel((1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2), (1, -1) * 7)
    pose = [0.1 * (k + 1) * (-1) ** k for k in range(14)]
    emu = make_emulator(EmulatorConfig.chain(14), through_horns(hold(cal.POSE_ZERO.q), horns))
    stored = cal.ExoCalibration(
        "pty-7", tuple(cal.JointCalibration(name, n, s) for name, n, s in zip(JOINT_NAMES, horns.n, horns.s)), cal.POSE_ZERO.q
    )
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))
    monkeypatch.setenv("HOMIE_EXO_SERIAL", "pty-7")
    cal.save(stored, cal.calibration_path("pty-7"))

    device = make_exo_input(emu.path, g1)
    device.start()  # the operator holds the start pose
    try:
        t_moved = time.time_ns()
        emu.set_motion(through_horns(hold(pose), horns))
        frame = wait_until(lambda: (f := device.read(0.0)) is not None and f.arms is not None
                           and np.allclose(f.arms, pose, atol=0.002) and f, 3.0)
        t_after_read = time.time_ns()
        assert frame, device.read(0.0)
        # The reading's own time, taken by the bus thread: after the arms moved, before read() returned.
        assert frame.t_sample_ns is not None and t_moved < frame.t_sample_ns < t_after_read
        emu.set_silent(3)
        assert wait_until(lambda: device.read(0.0).arms is None, 3.0)  # VALID clear: the robot keeps its own targets
    finally:
        device.close()


def test_exo_input_without_calibration_says_so(make_emulator, monkeypatch, tmp_path, g1):
    emu = make_emulator(EmulatorConfig.chain(14))
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))
    monkeypatch.setenv("HOMIE_EXO_SERIAL", "pty-8")
    with pytest.raises(InputError, match="run the calibration first"):
        make_exo_input(emu.path, g1)
    with pytest.raises(InputError, match="needs the U2D2 device"):
        make_exo_input(None, g1)
