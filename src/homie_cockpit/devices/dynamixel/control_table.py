"""The XL330-M288-T control table: the addresses homie uses, with a servo's access rules.

Addresses, sizes and defaults follow the ROBOTIS e-Manual (docs/devices.md §1.6). A servo's
memory is one bytearray; `read` and `write` return the status error a real servo would
(access error on an undefined or read-only address, or on EEPROM while torque is on;
data length error on a partial field; data range error on a value outside its limits),
so a driver's error handling is tested against the rules it meets on hardware.
"""

from __future__ import annotations

from dataclasses import dataclass

from homie_cockpit.devices.dynamixel import protocol as p

MODEL_XL330_M288 = 1200

# addresses the driver and the emulator both name
ADDR_MODEL_NUMBER = 0
ADDR_FIRMWARE_VERSION = 6
ADDR_ID = 7
ADDR_BAUD_RATE = 8
ADDR_RETURN_DELAY_TIME = 9
ADDR_DRIVE_MODE = 10
ADDR_OPERATING_MODE = 11
ADDR_TORQUE_ENABLE = 64
ADDR_STATUS_RETURN_LEVEL = 68
ADDR_HARDWARE_ERROR_STATUS = 70
ADDR_GOAL_POSITION = 116
ADDR_REALTIME_TICK = 120
ADDR_PRESENT_VELOCITY = 128
ADDR_PRESENT_POSITION = 132
LEN_PRESENT_POSITION = 4

EEPROM_END = 64  # addresses below this are EEPROM: writable only with torque off

# XL330 baud-rate register (addr 8) values
BAUD_CODES: dict[int, int] = {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000, 6: 4_000_000}
BAUD_TO_CODE: dict[int, int] = {b: c for c, b in BAUD_CODES.items()}


@dataclass(frozen=True)
class Field:
    addr: int
    size: int
    name: str
    writable: bool
    default: int = 0
    lo: int = 0
    hi: int = 0
    signed: bool = False


def _f(addr: int, size: int, name: str, default: int = 0, lo: int | None = None, hi: int | None = None, *, signed: bool = False) -> Field:
    """A writable field; with no limits given, a read-only one."""
    if lo is None:
        return Field(addr, size, name, False, default, signed=signed)
    return Field(addr, size, name, True, default, lo, hi if hi is not None else lo, signed)


FIELDS: tuple[Field, ...] = (
    _f(0, 2, "model_number", MODEL_XL330_M288),
    _f(2, 4, "model_information"),
    _f(6, 1, "firmware_version", 52),
    _f(7, 1, "id", 1, 0, 252),
    _f(8, 1, "baud_rate", 1, 0, 6),
    _f(9, 1, "return_delay_time", 250, 0, 254),
    _f(10, 1, "drive_mode", 0, 0, 13),
    _f(11, 1, "operating_mode", 3, 0, 16),
    _f(12, 1, "secondary_id", 255, 0, 255),
    _f(13, 1, "protocol_type", 2, 1, 2),
    _f(20, 4, "homing_offset", 0, -1_044_479, 1_044_479, signed=True),
    _f(24, 4, "moving_threshold", 10, 0, 1023),
    _f(31, 1, "temperature_limit", 70, 0, 100),
    _f(32, 2, "max_voltage_limit", 70, 31, 70),
    _f(34, 2, "min_voltage_limit", 35, 31, 70),
    _f(36, 2, "pwm_limit", 885, 0, 885),
    _f(38, 2, "current_limit", 1750, 0, 1750),
    _f(44, 4, "velocity_limit", 445, 0, 2047),
    _f(48, 4, "max_position_limit", 4095, 0, 4095),
    _f(52, 4, "min_position_limit", 0, 0, 4095),
    _f(60, 1, "startup_configuration", 0, 0, 3),
    _f(63, 1, "shutdown", 53, 0, 255),
    _f(64, 1, "torque_enable", 0, 0, 1),
    _f(65, 1, "led", 0, 0, 1),
    _f(68, 1, "status_return_level", 2, 0, 2),
    _f(69, 1, "registered_instruction"),
    _f(70, 1, "hardware_error_status"),
    _f(98, 1, "bus_watchdog", 0, 0, 127),
    _f(116, 4, "goal_position", 0, -1_048_575, 1_048_575, signed=True),
    _f(120, 2, "realtime_tick"),
    _f(122, 1, "moving"),
    _f(126, 2, "present_current", signed=True),
    _f(128, 4, "present_velocity", signed=True),
    _f(132, 4, "present_position", signed=True),
    _f(144, 2, "present_input_voltage", 50),
    _f(146, 1, "present_temperature", 30),
)

TABLE_SIZE = 147  # one past Present Temperature; a read beyond it is an access error

_OWNER: list[Field | None] = [None] * TABLE_SIZE
for _fld in FIELDS:
    for _a in range(_fld.addr, _fld.addr + _fld.size):
        _OWNER[_a] = _fld


def field(name: str) -> Field:
    for f in FIELDS:
        if f.name == name:
            return f
    raise KeyError(name)


class ControlTable:
    """One servo's memory. Gaps between fields read as zero, as reserved bytes do."""

    def __init__(self, **overrides: int) -> None:
        self.mem = bytearray(TABLE_SIZE)
        for f in FIELDS:
            self.set(f.name, overrides.pop(f.name, f.default))
        if overrides:
            raise KeyError(f"unknown control-table fields: {', '.join(overrides)}")

    def get(self, name: str) -> int:
        f = field(name)
        return int.from_bytes(self.mem[f.addr : f.addr + f.size], "little", signed=f.signed)

    def set(self, name: str, value: int) -> None:
        """Set a field from inside the servo (no access rules); wraps to the field's size."""
        f = field(name)
        value &= (1 << (8 * f.size)) - 1
        self.mem[f.addr : f.addr + f.size] = value.to_bytes(f.size, "little")

    def read(self, addr: int, length: int) -> tuple[int, bytes]:
        """(error, data) for a host Read; data is empty on error."""
        if length < 1 or addr < 0 or addr + length > TABLE_SIZE:
            return p.ERR_ACCESS, b""
        return p.ERR_NONE, bytes(self.mem[addr : addr + length])

    def check_write(self, addr: int, data: bytes) -> int:
        """The error a host Write of `data` at `addr` gets; ERR_NONE when it may go ahead."""
        end = addr + len(data)
        if not data or addr < 0 or end > TABLE_SIZE:
            return p.ERR_ACCESS
        a = addr
        while a < end:
            f = _OWNER[a]
            if f is None or not f.writable:
                return p.ERR_ACCESS
            if a != f.addr or f.addr + f.size > end:
                return p.ERR_DATA_LENGTH
            if f.addr < EEPROM_END and self.get("torque_enable"):
                return p.ERR_ACCESS  # EEPROM is locked while torque is on
            value = int.from_bytes(data[a - addr : a - addr + f.size], "little", signed=f.signed)
            if not f.lo <= value <= f.hi:
                return p.ERR_DATA_RANGE
            a += f.size
        return p.ERR_NONE

    def write(self, addr: int, data: bytes) -> int:
        err = self.check_write(addr, data)
        if err == p.ERR_NONE:
            self.mem[addr : addr + len(data)] = data
        return err
