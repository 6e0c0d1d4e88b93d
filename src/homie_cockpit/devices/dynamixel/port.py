"""The SDK's serial port, changed in two ways that matter on a 2-core cockpit PC.

- It waits for bytes in `select` instead of polling `read()` in a loop: the stock
  `PortHandler` spins one core at 100% per bus (docs/devices.md §2.2) and, in one process,
  holds the GIL against the command sender. `select` returns the moment a byte arrives,
  so nothing is slower.
- Its packet timeout uses this port's latency timer, not the SDK's module-wide
  `LATENCY_TIMER = 16`: a 1 ms adapter then gives up on a silent servo in about 6 ms
  instead of 36, and a 16 ms one is never cut short.

It also knows the adapter's USB facts: the FTDI latency timer in sysfs and the serial
number that keys the calibration file.
"""

from __future__ import annotations

import contextlib
import os
import select
import termios
from pathlib import Path

from dynamixel_sdk import PortHandler

FTDI_DEFAULT_LATENCY_MS = 16
# What a serial device that vanished mid-call raises: pyserial's SerialException is an
# OSError, but its input flush goes to termios.tcflush, which raises termios.error (not an
# OSError) on an unplugged adapter; missing it killed the reader thread.
PORT_ERRORS: tuple[type[BaseException], ...] = (OSError, termios.error)
SDK_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600,
             1000000, 1152000, 2000000, 2500000, 3000000, 3500000, 4000000)


class WaitingPort(PortHandler):
    """A `PortHandler` that sleeps in select while it waits and owns its latency timer."""

    def __init__(self, port_name: str, latency_timer_ms: float = FTDI_DEFAULT_LATENCY_MS, extra_timeout_ms: float = 0.0) -> None:
        super().__init__(port_name)
        self.latency_timer_ms = latency_timer_ms
        self.extra_timeout_ms = extra_timeout_ms  # e.g. the servos' Return Delay Times, which the SDK ignores

    def setPacketTimeout(self, packet_length: int) -> None:
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_timer_ms + 2.0 + self.extra_timeout_ms

    def clearPort(self) -> None:
        """Drop what has arrived and not been read. dynamixel-sdk 3.8 flushes the output here
        instead (4.x fixed it); homie's settle after a failed read needs the input gone, on
        either (LeRobot pins dynamixel-sdk < 3.9)."""
        self.ser.reset_input_buffer()

    def readPort(self, length: int) -> bytes:
        data = self.ser.read(length)
        if data:
            return data
        left_ms = self.packet_timeout - self.getTimeSinceStart()
        if left_ms > 0:
            select.select([self.ser.fileno()], [], [], left_ms / 1000.0)
            data = self.ser.read(length)
        return data


def open_port(path: str, baud: int, latency_timer_ms: float, extra_timeout_ms: float = 0.0) -> WaitingPort:
    """Open `path` at `baud`; raises OSError or ValueError saying which part failed."""
    if baud not in SDK_BAUDS:
        raise ValueError(f"{baud} baud is not one the dynamixel SDK can set ({', '.join(map(str, SDK_BAUDS))})")
    port = WaitingPort(path, latency_timer_ms, extra_timeout_ms)
    port.baudrate = baud
    port.openPort()  # pyserial raises SerialException (an OSError) when the device is absent
    return port


def close_port(port: WaitingPort | None) -> None:
    if port is not None and port.ser is not None:
        with contextlib.suppress(Exception):  # closing a vanished device may fail in many ways
            port.closePort()


def _tty_name(path: str) -> str:
    return os.path.basename(os.path.realpath(path))


def latency_timer_file(path: str) -> Path:
    return Path("/sys/bus/usb-serial/devices") / _tty_name(path) / "latency_timer"


def read_latency_timer(path: str) -> int | None:
    """The FTDI latency timer (ms) of the adapter behind `path`; None for a pty or CDC-ACM device."""
    try:
        return int(latency_timer_file(path).read_text().strip())
    except (OSError, ValueError):
        return None


def usb_serial(path: str) -> str | None:
    """The USB serial number of the adapter behind `path` (None for a pty)."""
    try:
        from serial.tools import list_ports
    except ImportError:
        return None
    real = os.path.realpath(path)
    for info in list_ports.comports():
        if os.path.realpath(info.device) == real:
            return info.serial_number
    return None
