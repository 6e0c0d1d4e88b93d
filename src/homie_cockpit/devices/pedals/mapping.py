"""Pedal readings -> the loco command C_t = [vx, vy = 0, yaw_rate, height] (docs/devices.md §4.5).

A pedal travels 40° of its pot's 270°, about 600 of 4096 counts, so each is calibrated
between its rest and full-press readings. Then, per frame (about 500 Hz):

- x = (r − r_rest)/(r_full − r_rest), a dead zone at rest and a saturation at full
  press rescaled so x' still spans [0, 1];
- a first-order low-pass on x' (a foot trembles; the robot should not);
- the buttons are momentary: a debounced press toggles its direction, and only while its
  pedal is released (x' < `released_below`), so the robot never reverses mid-stride.
  A press with the pedal down is ignored, not remembered.

Output: yaw_rate = s_turn·x'₀·ω_max, height = H_max − x'₁·(H_max − H_min) (a released
pedal stands tall), vx = s_dir·x'₂·V_max, with V_max and ω_max the robot profile's
limits in the chosen direction, so the command never leaves them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from homie_common.profiles import LocoLimits

YAW, HEIGHT, SPEED = 0, 1, 2  # pedal order in the frame
TURN_BUTTON, DIR_BUTTON = 0, 1  # button order: toggles s_turn (yaw pedal), s_dir (speed pedal)
BUTTON_PEDAL = {TURN_BUTTON: YAW, DIR_BUTTON: SPEED}
PEDAL_NAMES = ("yaw", "height", "speed")


@dataclass(frozen=True)
class PedalCalibration:
    rest: tuple[float, float, float]
    full: tuple[float, float, float]

    @classmethod
    def default(cls) -> PedalCalibration:
        """A pot mounted mid-range, as docs/devices.md §4.5 advises: 600 counts of travel around 2048."""
        return cls((1750.0, 1750.0, 1750.0), (2350.0, 2350.0, 2350.0))


@dataclass(frozen=True)
class PedalConfig:
    dead_zone: float = 0.04  # of travel, at rest
    saturation: float = 0.03  # of travel, at full press
    cutoff_hz: float = 8.0  # low-pass
    debounce_s: float = 0.02
    released_below: float = 0.02  # x' under this counts as released, for the toggles


def shape(x: np.ndarray, dead_zone: float, saturation: float) -> np.ndarray:
    """Dead zone at rest and saturation at full press, rescaled to [0, 1]."""
    return np.clip((np.asarray(x, float) - dead_zone) / (1.0 - dead_zone - saturation), 0.0, 1.0)


@dataclass
class Debounced:
    """A button's stable state: a change counts once it has held for `debounce_s`."""

    debounce_s: float
    stable: bool = False
    _raw: bool = False
    _since: float = 0.0

    def update(self, raw: bool, t: float) -> bool:
        """True exactly once per debounced press (the rising edge of the stable state)."""
        if raw != self._raw:
            self._raw, self._since = raw, t
        if raw != self.stable and t - self._since >= self.debounce_s:
            self.stable = raw
            return raw
        return False


@dataclass
class PedalState:
    calibration: PedalCalibration
    config: PedalConfig = field(default_factory=PedalConfig)
    x: np.ndarray = field(default_factory=lambda: np.zeros(3))  # filtered x'
    s_turn: int = 1
    s_dir: int = 1
    toggles: int = 0
    ignored_presses: int = 0  # presses while the pedal was down
    _t: float | None = None
    _buttons: list[Debounced] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._buttons = [Debounced(self.config.debounce_s) for _ in range(2)]
        rest, full = np.array(self.calibration.rest), np.array(self.calibration.full)
        if np.any(rest == full):
            raise ValueError("every pedal needs rest != full")
        self._rest, self._travel = rest, full - rest

    def update(self, pots: tuple[int, int, int] | np.ndarray, buttons: tuple[int, int] | np.ndarray, t: float) -> None:
        """One frame: its three pot readings and two button levels, at time t (s)."""
        c = self.config
        raw = np.clip((np.asarray(pots, float) - self._rest) / self._travel, 0.0, 1.0)
        target = shape(raw, c.dead_zone, c.saturation)
        if self._t is None:
            self.x = target
        else:
            dt = max(0.0, t - self._t)
            alpha = 1.0 - math.exp(-2.0 * math.pi * c.cutoff_hz * dt)
            self.x = self.x + alpha * (target - self.x)
        self._t = t
        for b, level in enumerate(buttons):
            if self._buttons[b].update(bool(level), t):
                # Judge "released" on the unfiltered pedal too: a foot already pressing counts.
                pedal = BUTTON_PEDAL[b]
                if max(self.x[pedal], target[pedal]) < c.released_below:
                    if b == TURN_BUTTON:
                        self.s_turn = -self.s_turn
                    else:
                        self.s_dir = -self.s_dir
                    self.toggles += 1
                else:
                    self.ignored_presses += 1

    def command(self, limits: LocoLimits) -> np.ndarray:
        """C_t = [vx, 0, yaw_rate, height], inside `limits`."""
        v_max = limits.vx[1] if self.s_dir > 0 else -limits.vx[0]
        w_max = limits.yaw_rate[1] if self.s_turn > 0 else -limits.yaw_rate[0]
        h_min, h_max = limits.height
        vx = self.s_dir * self.x[SPEED] * v_max
        yaw = self.s_turn * self.x[YAW] * w_max
        height = h_max - self.x[HEIGHT] * (h_max - h_min)
        cmd = np.array([vx, 0.0, yaw, height])
        return np.clip(cmd, limits.lower(), limits.upper())
