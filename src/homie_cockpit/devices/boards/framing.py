"""The boards' serial framing (docs/devices.md §4.2) and a decoder that survives a noisy line.

    A5 5A | type u8 | seq u8 | len u8 | payload (len bytes, LE u16) | CRC-16/CCITT-FALSE (LE)

The CRC covers type through payload (poly 0x1021, init 0xFFFF; check value 0x29B1). A
UART loses and flips bits, so `FrameDecoder.feed` never raises: a bad length or CRC
drops one byte and the search for the next sync starts again from there, so the stream
is back in sync at the next intact frame. Every dropped thing is counted by reason, and
a gap in a type's `seq` counts the frames lost in between.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

SYNC = b"\xa5\x5a"
HEADER_LEN = 5  # sync, type, seq, len
CRC_LEN = 2
MAX_PAYLOAD = 64

TYPE_LEFT_GLOVE = 0x01
TYPE_RIGHT_GLOVE = 0x02
TYPE_PEDALS = 0x10


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_TABLE = _crc_table()


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE: `crc16(b"123456789") == 0x29B1`."""
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ _TABLE[((crc >> 8) ^ b) & 0xFF]
    return crc


def encode(frame_type: int, seq: int, values: tuple[int, ...] | list[int]) -> bytes:
    """One frame carrying `values` as little-endian u16."""
    payload = struct.pack(f"<{len(values)}H", *values)
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes is over the {MAX_PAYLOAD}-byte limit")
    body = bytes((frame_type & 0xFF, seq & 0xFF, len(payload))) + payload
    return SYNC + body + struct.pack("<H", crc16(body))


def frame_len(n_values: int) -> int:
    return HEADER_LEN + 2 * n_values + CRC_LEN


@dataclass(frozen=True, slots=True)
class Frame:
    type: int
    seq: int
    values: tuple[int, ...]  # the payload's u16s


@dataclass
class DecoderStats:
    """What the decoder saw. `dropped` reasons: crc, length (odd, too long, or wrong for its type)."""

    frames: int = 0
    garbage_bytes: int = 0  # bytes skipped while looking for a sync
    dropped: dict[str, int] = field(default_factory=lambda: {"crc": 0, "length": 0})
    lost: int = 0  # frames missing according to the seq counters

    def as_dict(self) -> dict:
        return {"frames": self.frames, "garbage_bytes": self.garbage_bytes, "dropped": dict(self.dropped), "lost": self.lost}


class FrameDecoder:
    """Bytes in, whole frames out; keeps a partial frame between calls.

    `lengths` (type -> payload length) makes a frame of a known type with another length
    a bad frame (a flipped `len` would otherwise swallow the next frame); types not in it
    pass with any even length up to 64.
    """

    def __init__(self, lengths: dict[int, int] | None = None) -> None:
        self.lengths = dict(lengths or {})
        self.stats = DecoderStats()
        self._buf = bytearray()
        self._last_seq: dict[int, int] = {}

    def feed(self, data: bytes) -> list[Frame]:
        buf = self._buf
        buf += data
        out: list[Frame] = []
        pos = 0
        n = len(buf)
        while True:
            i = buf.find(SYNC, pos)
            if i < 0:
                # Keep a trailing A5: it may be the first half of the next sync.
                keep = 1 if n > pos and buf[n - 1] == 0xA5 else 0
                self.stats.garbage_bytes += n - pos - keep
                pos = n - keep
                break
            self.stats.garbage_bytes += i - pos
            pos = i
            if n - pos < HEADER_LEN:
                break
            ftype, length = buf[pos + 2], buf[pos + 4]
            expected = self.lengths.get(ftype)
            if length > MAX_PAYLOAD or length % 2 or (expected is not None and length != expected):
                self._drop("length")
                pos += 1
                continue
            end = pos + HEADER_LEN + length + CRC_LEN
            if end > n:
                break
            body = bytes(buf[pos + 2 : end - CRC_LEN])
            if crc16(body) != buf[end - 2] | (buf[end - 1] << 8):
                self._drop("crc")
                pos += 1
                continue
            seq = body[1]
            out.append(Frame(ftype, seq, struct.unpack(f"<{length // 2}H", body[3:])))
            self._count_seq(ftype, seq)
            pos = end
        del buf[:pos]
        return out

    def _drop(self, reason: str) -> None:
        self.stats.dropped[reason] += 1
        self.stats.garbage_bytes += 1  # the byte given up to resync

    def _count_seq(self, ftype: int, seq: int) -> None:
        self.stats.frames += 1
        last = self._last_seq.get(ftype)
        if last is not None and seq != last:  # the same seq again is a repeat, not 255 lost
            self.stats.lost += (seq - last - 1) & 0xFF
        self._last_seq[ftype] = seq

    def reset(self) -> None:
        """Forget the partial frame and the seq counters (after reopening a device)."""
        self._buf.clear()
        self._last_seq.clear()
