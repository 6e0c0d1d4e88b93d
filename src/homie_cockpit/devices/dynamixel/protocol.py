"""DYNAMIXEL Protocol 2.0 framing: CRC-16, byte stuffing, packet builders and a stream parser.

The emulator builds every byte it sends with these functions and parses what the host
sends with `PacketParser`, so its wire format is checked against the real SDK in the tests
rather than assumed. Layout (docs/devices.md §1.2)::

    FF FF FD 00 | ID | LEN_L LEN_H | INST | params ... | CRC_L CRC_H

LEN counts INST, the (stuffed) params and the CRC. The CRC is CRC-16/BUYPASS (polynomial
0x8005, initial 0, no reflection, no final XOR) over everything from the first FF to the
last parameter, after stuffing.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

HEADER = b"\xff\xff\xfd"
RESERVED = 0x00
BROADCAST_ID = 0xFE
MAX_ID = 252

# instructions
PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
FACTORY_RESET = 0x06
REBOOT = 0x08
CLEAR = 0x10
STATUS = 0x55
SYNC_READ = 0x82
SYNC_WRITE = 0x83
FAST_SYNC_READ = 0x8A
BULK_READ = 0x92
BULK_WRITE = 0x93
FAST_BULK_READ = 0x9A

# error numbers of the status packet's ERR byte (bits 0..6); bit 7 is the hardware alert
ERR_NONE = 0
ERR_RESULT_FAIL = 1
ERR_INSTRUCTION = 2
ERR_CRC = 3
ERR_DATA_RANGE = 4
ERR_DATA_LENGTH = 5
ERR_DATA_LIMIT = 6
ERR_ACCESS = 7
ERR_ALERT_BIT = 0x80

ERROR_NAMES = {
    ERR_RESULT_FAIL: "result fail",
    ERR_INSTRUCTION: "instruction error",
    ERR_CRC: "CRC error",
    ERR_DATA_RANGE: "data range error",
    ERR_DATA_LENGTH: "data length error",
    ERR_DATA_LIMIT: "data limit error",
    ERR_ACCESS: "access error",
}

MAX_LENGTH = 1024  # the SDK's own buffer limit; longer LEN fields are line noise


def _crc_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x8005) if c & 0x8000 else (c << 1)
        table.append(c & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """CRC-16/BUYPASS, MSB first; pass `crc` to continue a running CRC (Fast Sync Read)."""
    t = _CRC_TABLE
    for b in data:
        crc = ((crc << 8) ^ t[((crc >> 8) ^ b) & 0xFF]) & 0xFFFF
    return crc


def stuff(payload: bytes) -> bytes:
    """Insert an FD after every FF FF FD in INST..params, so the header never appears inside."""
    out = bytearray()
    for b in payload:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(payload: bytes) -> bytes:
    """Drop the FD that follows every FF FF FD (the inverse of `stuff`)."""
    out = bytearray()
    i, n = 0, len(payload)
    while i < n:
        b = payload[i]
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF and i + 1 < n and payload[i + 1] == 0xFD:
            i += 1  # skip the stuffed copy
        i += 1
    return bytes(out)


def _frame(dxl_id: int, body: bytes) -> bytes:
    stuffed = stuff(body)
    head = HEADER + bytes((RESERVED, dxl_id)) + struct.pack("<H", len(stuffed) + 2)
    pkt = head + stuffed
    return pkt + struct.pack("<H", crc16(pkt))


def instruction(dxl_id: int, inst: int, params: bytes = b"") -> bytes:
    """An instruction packet as the host sends it (stuffed, CRC appended)."""
    return _frame(dxl_id, bytes((inst,)) + params)


def status(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    """A servo's status packet (INST 0x55, the error byte, then the params)."""
    return _frame(dxl_id, bytes((STATUS, error & 0xFF)) + params)


def fast_sync_header(n_servos: int, data_length: int) -> bytes:
    """Start of the combined Fast Sync Read reply: ID 0xFE, LEN = 1 + n·(4 + L), INST 0x55."""
    return HEADER + bytes((RESERVED, BROADCAST_ID)) + struct.pack("<H", 1 + n_servos * (4 + data_length)) + b"\x55"


def fast_sync_block(prefix: bytes, dxl_id: int, error: int, data: bytes) -> bytes:
    """One servo's block `ERR ID data CRC`; the CRC runs over every byte of the packet so far.

    Fast Sync Read blocks are not stuffed (e-Manual), so `data` goes out as it is.
    """
    body = bytes((error & 0xFF, dxl_id)) + data
    return body + struct.pack("<H", crc16(body, crc16(prefix)))


@dataclass(frozen=True)
class Packet:
    """A parsed packet: params are unstuffed; `crc_ok` False means it arrived damaged."""

    dxl_id: int
    inst: int
    params: bytes
    crc_ok: bool = True
    wire_len: int = 0  # bytes it took on the wire, stuffing included


class PacketParser:
    """Finds packets in a byte stream, resynchronising on noise, a bad length or a bad CRC."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[Packet]:
        self._buf += data
        out: list[Packet] = []
        while True:
            pkt = self._next()
            if pkt is None:
                return out
            out.append(pkt)

    def _next(self) -> Packet | None:
        buf = self._buf
        while True:
            i = buf.find(HEADER)
            if i < 0:
                del buf[: max(0, len(buf) - 2)]  # keep a possible partial header
                return None
            if i:
                del buf[:i]
            if len(buf) < 7:
                return None
            if buf[3] != RESERVED:  # FF FF FD FD is stuffed data, not a header
                del buf[:1]
                continue
            length = buf[5] | (buf[6] << 8)
            if length < 3 or length > MAX_LENGTH:
                del buf[:1]
                continue
            total = 7 + length
            if len(buf) < total:
                return None
            raw = bytes(buf[:total])
            crc_ok = crc16(raw[:-2]) == (raw[-2] | (raw[-1] << 8))
            if not crc_ok:
                del buf[:3]  # the rest may hold the next real header
                return Packet(raw[4], raw[7], b"", crc_ok=False, wire_len=total)
            del buf[:total]
            return Packet(raw[4], raw[7], unstuff(raw[8:-2]), wire_len=total)
