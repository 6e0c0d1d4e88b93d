"""Fixtures: emulated servo chains on ptys (stopped after each test) and SDK ports to them."""

from __future__ import annotations

import pytest
from dynamixel_sdk import PacketHandler, PortHandler

from homie_cockpit.devices.dynamixel.emulator import EmulatorConfig, ServoChainEmulator


@pytest.fixture
def make_emulator():
    """make_emulator(config=None, motion=None) -> a started in-process emulator."""
    started: list[ServoChainEmulator] = []

    def make(config: EmulatorConfig | None = None, motion=None) -> ServoChainEmulator:
        emu = ServoChainEmulator(config, motion).start()
        started.append(emu)
        return emu

    yield make
    for emu in started:
        emu.stop()


@pytest.fixture
def sdk_port():
    """sdk_port(path, baud=1_000_000) -> (stock PortHandler, PacketHandler 2.0), closed afterwards."""
    ports: list[PortHandler] = []

    def open_(path: str, baud: int = 1_000_000) -> tuple[PortHandler, PacketHandler]:
        port = PortHandler(path)
        assert port.openPort()
        assert port.setBaudRate(baud)
        ports.append(port)
        return port, PacketHandler(2.0)

    yield open_
    for port in ports:
        port.closePort()
