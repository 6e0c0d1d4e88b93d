"""Both gloves as one calibrated reading: a reader thread per board, curves applied on demand.

The readers keep the latest raw frame; `read()` turns it into flexion fractions and
angles without touching a port, so the sender never waits. A glove is `valid` only
while its board is healthy (frames fresh, port open); a hand group is only sent while
both are, since the packet has one HANDS_VALID bit for both hands.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from homie_cockpit.devices.boards.framing import TYPE_LEFT_GLOVE, TYPE_RIGHT_GLOVE
from homie_cockpit.devices.boards.reader import DEFAULT_BAUD, BoardConfig, BoardReader
from homie_cockpit.devices.gloves.calibration import GloveCalibration
from homie_cockpit.devices.gloves.channels import N_CHANNELS
from homie_cockpit.devices.gloves.curve import fractions_from_t

FRAME_TYPES = {"left": TYPE_LEFT_GLOVE, "right": TYPE_RIGHT_GLOVE}
GLOVE_PAYLOAD = 2 * N_CHANNELS
GLOVE_RATE_HZ = 300.0


@dataclass(frozen=True)
class GlovesConfig:
    left_port: str
    right_port: str
    baud: int = DEFAULT_BAUD
    stale_after_s: float = 0.1
    reopen_every_s: float = 0.5

    def board(self, side: str) -> BoardConfig:
        port = self.left_port if side == "left" else self.right_port
        return BoardConfig(port, f"{side} glove", self.baud, ((FRAME_TYPES[side], GLOVE_PAYLOAD),),
                           self.stale_after_s, self.reopen_every_s)


@dataclass(frozen=True)
class GloveSide:
    counts: np.ndarray  # 15 raw
    fractions: np.ndarray  # 15 in [0, 1]: 0 open, 1 closed or spread
    angles: np.ndarray  # 15 rad over the paper's ranges
    valid: bool
    t: float


class Gloves:
    def __init__(self, config: GlovesConfig, left: GloveCalibration, right: GloveCalibration) -> None:
        self.config = config
        self.calibrations = {"left": left, "right": right}
        self._curves = {}  # per side: r_open, r_close - r_open, κ, range (vectors over the 15 channels)
        for side, cal in self.calibrations.items():
            curves = cal.curves()
            r_open = np.array([c.r_open for c in curves])
            self._curves[side] = (r_open, np.array([c.r_close for c in curves]) - r_open,
                                  np.array([c.kappa for c in curves]), np.array([c.range_rad for c in curves]))
        self.readers = {side: BoardReader(config.board(side)) for side in ("left", "right")}

    def start(self) -> Gloves:
        for r in self.readers.values():
            r.start()
        return self

    def close(self) -> None:
        for r in self.readers.values():
            r.stop()

    def side(self, side: str) -> GloveSide | None:
        got = self.readers[side].latest(FRAME_TYPES[side])
        if got is None:
            return None
        frame, t = got
        counts = np.asarray(frame.values, float)
        r_open, span, kappa, ranges = self._curves[side]
        fractions = fractions_from_t((counts - r_open) / span, kappa)
        return GloveSide(counts, fractions, fractions * ranges, self.readers[side].healthy(), t)

    def read(self) -> tuple[GloveSide | None, GloveSide | None]:
        return self.side("left"), self.side("right")

    def healthy(self) -> bool:
        return all(r.healthy() for r in self.readers.values())

    def status(self) -> dict:
        out = {}
        for side, r in self.readers.items():
            s = r.status()
            g = self.side(side)
            s["reading"] = None if g is None else {"counts": [int(c) for c in g.counts],
                                                   "deg": [round(float(a), 1) for a in np.degrees(g.angles)]}
            out[f"glove_{side}"] = s
        return out
