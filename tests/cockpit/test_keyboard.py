"""Keyboard input on a real pseudo-terminal: keys in, teleop frames out."""

import os
import pty
import time

import numpy as np
import pytest

from homie_drive.frame import InputError
from homie_cockpit.inputs.keyboard import KeyboardInput
from tests.timing import scaled


def wait_for(cond, timeout=2.0):
    end = time.monotonic() + scaled(timeout)
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return False


def test_keys_drive_loco_arms_hands_and_quit(g1):
    master, slave = pty.openpty()
    kb = KeyboardInput(g1, fd=slave)
    kb.start()
    try:
        f = kb.read(0.0)
        assert f.arms is None and f.hands is None  # nothing snaps at start
        os.write(master, b"www a")  # vx up three times, space stops, then turn left
        os.write(master, b"ww2c")  # vx up twice, arm pose 2, close hands
        assert wait_for(lambda: kb.read(0).hands is not None)
        f = kb.read(0.0)
        assert f.loco[0] == pytest.approx(0.2) and f.loco[2] == pytest.approx(0.1)
        np.testing.assert_allclose(f.arms, g1.arm_poses["reach"])
        np.testing.assert_allclose(f.hands, g1.hand_poses["left_closed"] + g1.hand_poses["right_closed"])
        os.write(master, b"q")
        assert wait_for(lambda: kb.read(0) is None)
    finally:
        kb.close()
        os.close(master)
        os.close(slave)


def test_vx_clamped_to_profile_limits(g1):
    master, slave = pty.openpty()
    kb = KeyboardInput(g1, fd=slave)
    try:
        for _ in range(30):
            kb.on_key("w")
        assert kb.read(0).loco[0] == pytest.approx(g1.loco.vx[1])
    finally:
        os.close(master)
        os.close(slave)


def test_not_a_terminal_is_a_clear_error(g1, tmp_path):
    with open(tmp_path / "f", "w") as f:
        with pytest.raises(InputError, match="needs an interactive terminal"):
            KeyboardInput(g1, fd=f.fileno())
