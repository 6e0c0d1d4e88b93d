"""Every cockpit device emulated at once: the 14-servo exoskeleton, two gloves, the pedal box.

Each runs in its own forked process on its own pty (a real device does not share the
host's interpreter), moved by one `MotionScript` against a shared start time, and speaks
the exact bytes of the real one: Protocol 2.0 for the servos, the docs/devices.md §4.2 frames for the
boards. The emulated gloves and pedals come with their "factory" calibration (what the
wizard would measure on them), so the cockpit can run at once without calibrating.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from homie_cockpit.devices.boards.emulator import BoardEmulator, BoardSpec, ForkedEmulator
from homie_cockpit.devices.boards.framing import TYPE_PEDALS
from homie_cockpit.devices.dynamixel.emulator import EmulatorConfig, EmulatorProcess
from homie_cockpit.devices.dynamixel.motion import HornModel, through_horns
from homie_cockpit.devices.dynamixel.wire import WireConfig
from homie_cockpit.devices.gloves.calibration import GloveCalibration
from homie_cockpit.devices.gloves.gloves import FRAME_TYPES, GLOVE_RATE_HZ
from homie_cockpit.devices.gloves.sensor import GloveSensor
from homie_cockpit.devices.pedals.mapping import PedalCalibration
from homie_cockpit.devices.pedals.pedals import PEDAL_RATE_HZ
from homie_cockpit.devices.pedals.sensor import PedalSensor
from homie_cockpit.devices.rig.motion import DEMO, MotionScript, parse

DEVICE_NAMES = ("exo", "glove_left", "glove_right", "pedals")


@dataclass(frozen=True)
class EmulatedRigConfig:
    link_dir: str | None = None  # stable symlinks <dir>/<device> to the ptys (reopen after a restart)
    exo_baud: int = 1_000_000
    exo_wire_latency_ms: float | None = None  # None: replies at once; else the wire-time model
    glove_rate_hz: float = GLOVE_RATE_HZ
    pedal_rate_hz: float = PEDAL_RATE_HZ
    flip_every: int = 0  # boards: flip a bit in every Nth frame
    garbage_every: int = 0  # boards: garbage before every Mth frame
    seed: int = 0


class EmulatedRig:
    def __init__(self, script: MotionScript | None = None, config: EmulatedRigConfig | None = None) -> None:
        self.script = script or parse(DEMO, "demo")
        self.config = config or EmulatedRigConfig()
        self.sensors = {side: GloveSensor.default(side, self.config.seed) for side in ("left", "right")}
        self.pedal_sensor = PedalSensor()
        self.exo: EmulatorProcess | None = None
        self.boards: ForkedEmulator | None = None
        self.t0 = 0.0

    def _link(self, name: str) -> str | None:
        return os.path.join(self.config.link_dir, name) if self.config.link_dir else None

    def board_specs(self, t0: float) -> list[BoardSpec]:
        c, script = self.config, self.script
        specs = []
        for k, side in enumerate(("left", "right")):
            sensor = self.sensors[side]
            rng = np.random.default_rng(c.seed + k)
            specs.append(BoardSpec(
                f"glove_{side}", FRAME_TYPES[side], c.glove_rate_hz,
                lambda t, s=sensor, side=side, rng=rng: s.counts(script.glove(side, _since(t0)), rng),
                self._link(f"glove_{side}"), c.flip_every, c.garbage_every, c.seed + 10 + k,
            ))
        rng = np.random.default_rng(c.seed + 2)
        specs.append(BoardSpec(
            "pedals", TYPE_PEDALS, c.pedal_rate_hz,
            lambda t: self.pedal_sensor.values(script.pedals(_since(t0)), script.buttons(_since(t0)), rng),
            self._link("pedals"), c.flip_every, c.garbage_every, c.seed + 12,
        ))
        return specs

    def start(self) -> EmulatedRig:
        c = self.config
        if c.link_dir:
            os.makedirs(c.link_dir, exist_ok=True)
        self.t0 = t0 = time.monotonic()  # every device's motion runs on this one clock (fork keeps it)
        wire = WireConfig(c.exo_wire_latency_ms) if c.exo_wire_latency_ms is not None else None
        exo_cfg = EmulatorConfig.chain(14, 1, baud=c.exo_baud, wire=wire, link=self._link("exo"))
        arms = through_horns(lambda t: self.script.arms(_since(t0)), HornModel.identity())
        self.exo = EmulatorProcess(exo_cfg, arms).start()
        try:
            self.boards = ForkedEmulator(lambda: BoardEmulator(self.board_specs(t0))).start()
        except BaseException:
            self.stop()
            raise
        return self

    def start_boards(self) -> None:
        """(Re)start the board emulators alone: a glove or the pedal box plugged back in."""
        if self.boards is None or not self.boards.alive():
            self.boards = ForkedEmulator(lambda: BoardEmulator(self.board_specs(self.t0))).start()

    def stop_boards(self) -> None:
        """Stop the board emulators: every glove and the pedal box disappear (their ptys close)."""
        if self.boards is not None:
            self.boards.stop()
            self.boards = None

    def paths(self) -> dict[str, str]:
        out = {"exo": self.exo.path if self.exo else ""}
        out.update(self.boards.paths if self.boards else {})
        return out

    def glove_calibrations(self) -> dict[str, GloveCalibration]:
        return {side: s.calibration() for side, s in self.sensors.items()}

    def pedal_calibration(self) -> PedalCalibration:
        return self.pedal_sensor.calibration

    def stop(self) -> None:
        for emu in (self.boards, self.exo):
            if emu is not None:
                emu.stop()
        self.boards = self.exo = None

    def __enter__(self) -> EmulatedRig:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _since(t0: float) -> float:
    return time.monotonic() - t0
