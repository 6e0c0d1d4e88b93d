"""Pedals: travel, dead zones, low-pass, the direction toggles, and the box read through a pty."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from homie_cockpit.devices.boards.emulator import BoardEmulator, BoardSpec
from homie_cockpit.devices.boards.framing import TYPE_PEDALS
from homie_cockpit.devices.pedals import calibration as pcal
from homie_cockpit.devices.pedals.mapping import DIR_BUTTON, SPEED, TURN_BUTTON, YAW, PedalCalibration, PedalConfig, PedalState
from homie_cockpit.devices.pedals.pedals import PedalBoxConfig, Pedals
from homie_cockpit.devices.pedals.sensor import PedalSensor
from tests.timing import scaled

CAL = PedalCalibration.default()  # rest 1750, full 2350: 600 counts of travel
REST = (1750, 1750, 1750)
DT = 0.002  # 500 Hz


def counts(yaw: float = 0.0, height: float = 0.0, speed: float = 0.0) -> tuple[int, int, int]:
    return tuple(round(1750 + 600 * x) for x in (yaw, height, speed))


class Box:
    """A PedalState fed frame by frame at 500 Hz, as the reader thread does."""

    def __init__(self, config: PedalConfig | None = None) -> None:
        self.s = PedalState(CAL, config or PedalConfig(cutoff_hz=1e6))  # no low-pass unless asked
        self.t = 0.0

    def hold(self, seconds: float, pots=REST, buttons=(0, 0)) -> Box:
        for _ in range(max(1, round(seconds / DT))):
            self.s.update(pots, buttons, self.t)
            self.t += DT
        return self

    def press(self, button: int, pots=REST, seconds: float = 0.1) -> Box:
        b = [0, 0]
        b[button] = 1
        return self.hold(seconds, pots, tuple(b)).hold(0.1, pots)


# ---- the toggles ----------------------------------------------------------------------------
def test_a_press_with_the_pedal_released_toggles_its_direction(g1):
    box = Box().hold(0.1).press(DIR_BUTTON)
    assert box.s.s_dir == -1 and box.s.s_turn == 1 and box.s.toggles == 1
    box.press(DIR_BUTTON)
    assert box.s.s_dir == 1 and box.s.toggles == 2
    box.press(TURN_BUTTON)
    assert box.s.s_turn == -1 and box.s.s_dir == 1


def test_a_press_while_the_pedal_is_down_is_ignored_not_remembered():
    down = counts(speed=0.5)
    box = Box().hold(0.1, down).press(DIR_BUTTON, pots=down)
    assert box.s.s_dir == 1 and box.s.ignored_presses == 1
    box.hold(0.5)  # pedal released afterwards: the old press does not come back
    assert box.s.s_dir == 1 and box.s.toggles == 0


def test_the_other_pedal_being_down_does_not_block_a_toggle():
    box = Box().hold(0.1, counts(yaw=0.8)).press(DIR_BUTTON, pots=counts(yaw=0.8))
    assert box.s.s_dir == -1  # speed pedal released: its button toggles even while turning
    box.press(TURN_BUTTON, pots=counts(yaw=0.8))
    assert box.s.s_turn == 1  # the yaw pedal is down: its button does nothing


def test_holding_a_button_toggles_once_and_bounces_are_ignored():
    box = Box().hold(0.1)
    box.hold(2.0, buttons=(0, 1))
    assert box.s.toggles == 1
    box.hold(0.1)
    for _ in range(10):  # contact bounce: 10 ms pulses, each shorter than the 20 ms debounce
        box.hold(0.01, buttons=(1, 0)).hold(0.01)
    assert box.s.s_turn == 1 and box.s.toggles == 1


def test_a_toggle_only_counts_once_the_press_is_steady_for_the_debounce():
    box = Box().hold(0.1)
    box.hold(0.016, buttons=(1, 0))
    assert box.s.s_turn == 1
    box.hold(0.006, buttons=(1, 0))
    assert box.s.s_turn == -1


# ---- travel, dead zones, limits ------------------------------------------------------------------
def test_dead_zone_at_rest_saturation_at_full_and_the_profiles_limits(g1):
    lim = g1.loco
    box = Box().hold(0.1, counts(speed=0.03, yaw=0.02, height=0.035))
    assert np.allclose(box.s.command(lim), [0, 0, 0, lim.height[1]])
    box.hold(0.1, counts(speed=0.98, yaw=1.0, height=1.0))
    assert np.allclose(box.s.command(lim), [lim.vx[1], 0, lim.yaw_rate[1], lim.height[0]])
    box.hold(0.1, (4095, 4095, 4095))  # beyond full travel: still the limit
    assert np.allclose(box.s.command(lim), [lim.vx[1], 0, lim.yaw_rate[1], lim.height[0]])
    box.hold(0.1).press(DIR_BUTTON).press(TURN_BUTTON).hold(0.1, counts(speed=1.0, yaw=1.0))
    assert np.allclose(box.s.command(lim)[[0, 2]], [lim.vx[0], lim.yaw_rate[0]])  # backward top speed is -0.8
    half = Box().hold(0.1, counts(speed=0.5)).s.command(lim)[0]
    assert half == pytest.approx(lim.vx[1] * (0.5 - 0.04) / (1 - 0.04 - 0.03), abs=0.01)


def test_low_pass_smooths_a_step():
    box = Box(PedalConfig(cutoff_hz=8.0)).hold(0.1)
    box.hold(0.01, counts(speed=1.0))
    assert 0.2 < box.s.x[SPEED] < 0.6  # 10 ms into a step, with an 8 Hz cutoff (tau 20 ms)
    box.hold(0.2, counts(speed=1.0))
    assert box.s.x[SPEED] == pytest.approx(1.0, abs=1e-3)
    assert box.s.x[YAW] == 0.0


def test_calibration_refuses_a_pedal_that_barely_moved_and_round_trips(tmp_path):
    with pytest.raises(pcal.PedalCalibrationError, match="height"):
        pcal.solve(np.array([1700, 1700, 1700]), np.array([2300, 1750, 2300]))
    c = pcal.solve(np.array([1700, 1800, 1650]), np.array([2300, 2390, 2280]))
    path = pcal.save(c, "box1", pcal.calibration_path("box1", tmp_path))
    assert pcal.load(path) == c


# ---- through a pty -----------------------------------------------------------------------------
def test_the_pedal_box_on_a_pty_drives_the_command_and_toggles(g1):
    state = {"press": [0.0, 0.0, 0.0], "buttons": [0, 0]}
    sensor = PedalSensor()
    emu = BoardEmulator([BoardSpec("pedals", TYPE_PEDALS, 500.0,
                                   lambda t: sensor.values(state["press"], state["buttons"]))]).start()
    pedals = Pedals(PedalBoxConfig(emu.paths()["pedals"]), sensor.calibration, g1.loco).start()
    try:
        def settle(cond, timeout=3.0):
            end = time.monotonic() + scaled(timeout)
            while time.monotonic() < end:
                r = pedals.read()
                if r is not None and cond(r):
                    return r
                time.sleep(0.01)
            raise AssertionError(f"pedals never got there: {pedals.read()}")

        settle(lambda r: r.valid)
        state["buttons"] = [0, 1]
        settle(lambda r: r.s_dir == -1)
        state["buttons"] = [0, 0]
        state["press"] = [0.0, 0.0, 1.0]
        r = settle(lambda r: r.command[0] < -0.79)
        assert r.command[0] == pytest.approx(g1.loco.vx[0], abs=0.01) and r.valid
        assert pedals.reader.decoder.stats.lost == 0
    finally:
        pedals.close()
        emu.stop()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(30, 300), st.booleans(), st.booleans()), min_size=1, max_size=25))
def test_toggles_count_exactly_the_clean_presses_made_with_the_pedal_released(segments):
    """Segments of steady levels (each longer than the debounce): (ms, button down, speed pedal down)."""
    box = Box().hold(0.1)
    expected, before = 0, False
    for ms, button, pedal_down in segments:
        box.hold(ms / 1000, counts(speed=0.5 if pedal_down else 0.0), (0, int(button)))
        if button and not before and not pedal_down:
            expected += 1
        before = button
    assert box.s.toggles == expected
    assert box.s.s_dir == (-1) ** expected and box.s.s_turn == 1
