"""Fixtures: emulated servo chains on ptys (stopped after each test) and SDK ports to them."""

from __future__ import annotations

import sys

import pytest
from dynamixel_sdk import PacketHandler, PortHandler, port_handler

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
def sdk_port(monkeypatch):
    """sdk_port(path, baud=1_000_000) -> (stock PortHandler, PacketHandler 2.0), closed afterwards.

    The stock port polls `read()` in a loop and holds the GIL against the emulator's thread in
    this same process; each hand-over can wait a full switch interval (5 ms), and a few of them
    on a busy 2-core runner used up the SDK's 34 ms packet timeout (a CI failure). These tests
    check bytes, not timing, so the GIL is handed over sooner and the timeout is made roomier.
    """
    ports: list[PortHandler] = []
    monkeypatch.setattr(port_handler, "LATENCY_TIMER", 100)
    previous_interval = sys.getswitchinterval()
    sys.setswitchinterval(0.0005)

    def open_(path: str, baud: int = 1_000_000) -> tuple[PortHandler, PacketHandler]:
        port = PortHandler(path)
        assert port.openPort()
        assert port.setBaudRate(baud)
        ports.append(port)
        return port, PacketHandler(2.0)

    yield open_
    for port in ports:
        port.closePort()
    sys.setswitchinterval(previous_interval)
