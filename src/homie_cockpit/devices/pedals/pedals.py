"""The pedal box's reader: every frame goes through the mapping on the reader thread.

The debounce and the low-pass must see every sample at the board's rate (about 500 Hz),
not the sender's, so `PedalState.update` runs in the board reader's frame callback and
`read()` only takes the resulting command under a lock.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np

from homie_cockpit.devices.boards.framing import TYPE_PEDALS, Frame
from homie_cockpit.devices.boards.reader import DEFAULT_BAUD, BoardConfig, BoardReader
from homie_cockpit.devices.pedals.mapping import PedalCalibration, PedalConfig, PedalState
from homie_common.profiles import LocoLimits

PEDAL_PAYLOAD = 10  # 3 pots + 2 buttons, u16 each
PEDAL_RATE_HZ = 500.0


@dataclass(frozen=True)
class PedalBoxConfig:
    port: str
    baud: int = DEFAULT_BAUD
    stale_after_s: float = 0.1
    reopen_every_s: float = 0.5
    mapping: PedalConfig = field(default_factory=PedalConfig)

    def board(self) -> BoardConfig:
        return BoardConfig(self.port, "pedals", self.baud, ((TYPE_PEDALS, PEDAL_PAYLOAD),),
                           self.stale_after_s, self.reopen_every_s)


@dataclass(frozen=True)
class PedalReading:
    command: np.ndarray  # C_t = [vx, 0, yaw_rate, height]
    x: np.ndarray  # the three filtered pedal presses in [0, 1]
    raw: tuple[int, ...]  # the last frame's values
    s_turn: int
    s_dir: int
    valid: bool


class Pedals:
    def __init__(self, config: PedalBoxConfig, calibration: PedalCalibration, limits: LocoLimits) -> None:
        self.config = config
        self.limits = limits
        self.state = PedalState(calibration, config.mapping)
        self._lock = threading.Lock()
        self._raw: tuple[int, ...] = ()
        self.reader = BoardReader(config.board(), self._on_frame)

    def _on_frame(self, frame: Frame, t: float) -> None:
        v = frame.values
        with self._lock:
            self.state.update(v[0:3], v[3:5], t)
            self._raw = v

    def start(self) -> Pedals:
        self.reader.start()
        return self

    def close(self) -> None:
        self.reader.stop()

    def read(self) -> PedalReading | None:
        with self._lock:
            if not self._raw:
                return None
            s = self.state
            return PedalReading(s.command(self.limits), s.x.copy(), self._raw, s.s_turn, s.s_dir, self.reader.healthy())

    def healthy(self) -> bool:
        return self.reader.healthy()

    def status(self) -> dict:
        s = self.reader.status()
        r = self.read()
        s["reading"] = None if r is None else {
            "raw": list(r.raw), "x": [round(float(v), 3) for v in r.x], "s_turn": r.s_turn, "s_dir": r.s_dir,
            "command": [round(float(v), 3) for v in r.command], "toggles": self.state.toggles,
            "ignored_presses": self.state.ignored_presses,
        }
        return {"pedals": s}
