"""The inverse of a glove's calibration, for emulators: finger flexion -> the counts it sends.

Each emulated channel has its own open and closed reading (spans from the paper, offsets
and directions varied per channel and seed, as on a hand-built glove) and the same
exponential law the host's curve assumes, plus a few counts of noise. `calibration()`
is what a perfect calibration of this glove would store, for running without the wizard.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import numpy as np

from homie_cockpit.devices.gloves.calibration import ChannelCalibration, GloveCalibration
from homie_cockpit.devices.gloves.channels import ADC_MAX, CHANNEL_NAMES, CHANNELS, N_CHANNELS
from homie_cockpit.devices.gloves.curve import DEFAULT_KAPPA, t_from_fraction


@dataclass(frozen=True)
class GloveSensor:
    side: str
    r_open: tuple[float, ...]
    r_close: tuple[float, ...]
    kappa: float = DEFAULT_KAPPA
    noise_counts: float = 2.0

    @classmethod
    def default(cls, side: str, seed: int = 0, noise_counts: float = 2.0) -> GloveSensor:
        rng = random.Random(f"{side}-{seed}")
        r_open, r_close = [], []
        for spec in CHANNELS:
            span = spec.span_counts * rng.uniform(0.9, 1.1)
            direction = rng.choice((1, -1))
            start = rng.uniform(1400, 2700) - direction * span / 2
            r_open.append(round(start))
            r_close.append(round(start + direction * span))
        return cls(side, tuple(r_open), tuple(r_close), DEFAULT_KAPPA, noise_counts)

    def counts(self, fractions: np.ndarray, rng: np.random.Generator | None = None) -> list[int]:
        """15 raw readings for 15 flexion fractions (0 open, 1 closed or spread)."""
        t = t_from_fraction(np.asarray(fractions, float), self.kappa)
        r = np.asarray(self.r_open) + t * (np.asarray(self.r_close) - np.asarray(self.r_open))
        if rng is not None and self.noise_counts:
            r = r + rng.normal(0.0, self.noise_counts, N_CHANNELS)
        return [int(v) for v in np.clip(np.rint(r), 0, ADC_MAX)]

    def calibration(self, serial: str = "emulated") -> GloveCalibration:
        chans = tuple(ChannelCalibration(n, o, c, self.kappa) for n, o, c in zip(CHANNEL_NAMES, self.r_open, self.r_close))
        return GloveCalibration(self.side, f"{serial}-{self.side}", chans, "factory (emulator)")
