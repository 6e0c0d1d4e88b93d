"""The inverse of the pedal calibration, for emulators: presses and buttons -> frame values."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from homie_cockpit.devices.pedals.mapping import PedalCalibration


@dataclass(frozen=True)
class PedalSensor:
    calibration: PedalCalibration = field(default_factory=PedalCalibration.default)
    noise_counts: float = 1.5

    def values(self, press: Sequence[float], buttons: Sequence[int], rng: np.random.Generator | None = None) -> list[int]:
        """5 u16: three pot readings for presses in [0, 1], then the two buttons as 0/1."""
        rest, full = np.array(self.calibration.rest), np.array(self.calibration.full)
        r = rest + np.clip(np.asarray(press, float), 0.0, 1.0) * (full - rest)
        if rng is not None and self.noise_counts:
            r = r + rng.normal(0.0, self.noise_counts, 3)
        return [int(v) for v in np.clip(np.rint(r), 0, 4095)] + [1 if b else 0 for b in buttons]
