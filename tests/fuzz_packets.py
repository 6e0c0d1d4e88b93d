"""Malformed command packets of every docs/protocol.md class, each with the reason it must get."""

from __future__ import annotations

import math
import struct
import zlib
from typing import Iterator

import random

from homie_common.packet import ALL_VALID, PACKET_SIZE, CommandPacket, RejectReason, encode


def resign(b: bytes) -> bytes:
    return b[:124] + struct.pack("<I", zlib.crc32(b[:124]))


class PacketFactory:
    """Valid packets of one holder, and corrupted variants with their expected reason."""

    def __init__(self, source_id: int, epoch: int, seed: int = 0) -> None:
        self.source_id, self.epoch = source_id, epoch
        self.rng = random.Random(seed)
        self.seq = 0
        self.sent_valid: list[bytes] = []

    def valid(self, arms: tuple[float, ...] = (0.0,) * 14, t_send_ns: int = 0) -> bytes:
        self.seq += 1
        b = encode(CommandPacket(int(ALL_VALID), self.source_id, self.epoch, self.seq, t_send_ns,
                                 (0.0, 0.0, 0.0, 0.74), arms, (0,) * 14, 0.0))
        self.sent_valid.append(b)
        return b

    def _fresh_body(self) -> bytes:
        # A would-be-next packet, so only the corruption under test can reject it.
        return encode(CommandPacket(int(ALL_VALID), self.source_id, self.epoch, self.seq + 1, 0,
                                    (0.0, 0.0, 0.0, 0.74), (0.0,) * 14, (0,) * 14, 0.0))

    def malformed(self) -> tuple[bytes, RejectReason]:
        r = self.rng
        kind = r.randrange(0, 10)
        good = self._fresh_body()
        if kind == 0:  # wrong length, random content
            n = r.randrange(0, 300)
            n = n if n != PACKET_SIZE else 127
            return r.randbytes(n), RejectReason.LENGTH
        if kind == 1:  # random bytes of the right length (magic forced wrong)
            b = bytearray(r.randbytes(PACKET_SIZE))
            b[0] = ord("X")
            return bytes(b), RejectReason.MAGIC
        if kind == 2:
            return resign(bytes([good[0], good[1], r.randrange(2, 256)]) + good[3:]), RejectReason.VERSION
        if kind in (3, 4):  # one or more bit flips after the version byte
            b = bytearray(good)
            bits: set[int] = set()
            k = r.randrange(1, 4)
            while len(bits) < k:  # distinct bits: flipping one twice would undo it
                bits.add(r.randrange(24, PACKET_SIZE * 8))
            for bit in bits:
                b[bit // 8] ^= 1 << (bit % 8)
            return bytes(b), RejectReason.CRC
        if kind == 5:
            b = bytearray(good)
            b[3] |= r.choice([0x40, 0x80, 0xC0])
            return resign(bytes(b)), RejectReason.FLAGS
        if kind == 6:
            off = r.choice([20, 24, 28, 32, 36 + 4 * r.randrange(0, 14), 120])
            val = r.choice([math.nan, math.inf, -math.inf])
            return resign(good[:off] + struct.pack("<f", val) + good[off + 4:]), RejectReason.NONFINITE
        if kind == 7 and self.sent_valid:  # replay of an earlier accepted packet
            return r.choice(self.sent_valid), RejectReason.STALE_SEQ
        if kind == 8:  # someone else, or a stale epoch
            sid, ep = (self.source_id + 1, self.epoch) if r.random() < 0.5 else (self.source_id, self.epoch + 1)
            b = encode(CommandPacket(int(ALL_VALID), sid, ep, self.seq + 1, 0, (0.0, 0.0, 0.0, 0.74),
                                     (0.0,) * 14, (0,) * 14, 0.0))
            return b, RejectReason.NOT_OWNER
        b = bytearray(good)  # a burst of zeros over the end: CRC
        start = r.randrange(4, 120)
        b[start:] = bytes(PACKET_SIZE - start)
        return bytes(b), RejectReason.CRC

    def stream(self, n_malformed: int, per_valid: int = 2) -> Iterator[tuple[bytes, RejectReason | None]]:
        """Valid packets with `per_valid` malformed ones after each, sometimes in bursts of 20."""
        k = 0
        while k < n_malformed:
            yield self.valid(), None
            burst = 20 if self.rng.random() < 0.02 else per_valid
            for _ in range(min(burst, n_malformed - k)):
                yield self.malformed()
                k += 1
