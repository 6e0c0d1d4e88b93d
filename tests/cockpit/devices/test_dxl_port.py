"""The exoskeleton's serial port: what homie relies on, whichever dynamixel-sdk is installed."""

from __future__ import annotations

import os
import time
import tty

from homie_cockpit.devices.dynamixel.port import close_port, open_port


def test_clear_port_drops_bytes_that_arrived_unread():
    """A failed read's late replies must be gone before the next transaction (bus._settle).
    dynamixel-sdk 3.8's own clearPort only flushes the output; homie's drops the input."""
    controller, device = os.openpty()
    tty.setraw(device)
    port = open_port(os.ttyname(device), 1_000_000, latency_timer_ms=1.0)
    try:
        os.write(controller, b"\xff\xff\xfd\x00late reply")
        time.sleep(0.05)
        port.clearPort()
        os.write(controller, b"fresh")
        time.sleep(0.05)
        assert port.readPort(64) == b"fresh"
    finally:
        close_port(port)
        os.close(controller)
        os.close(device)
