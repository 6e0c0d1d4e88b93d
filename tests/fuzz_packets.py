"""Malformed command packets of every docs/protocol.md class, each with the reason it must get.

The holder's packets are authenticated (v2, tagged with its lease secret), as the robot
wants them by default. A corruption that keeps the header intact is judged by the tag, so
which reason a random bit flip earns depends on where it lands; `reason_for` works that out
with the real decoder and the holder's key, in the robot's order.
"""

from __future__ import annotations

import math
import random
import struct
from typing import Iterator

from homie_common.packet import ALL_VALID, PACKET_SIZE, CommandPacket, RejectReason, authentic, decode, encode, tag

N_REASONS = len(RejectReason)


class PacketFactory:
    """Valid packets of one holder, and corrupted variants with their expected reason."""

    def __init__(self, source_id: int, epoch: int, key: bytes, seed: int = 0) -> None:
        self.source_id, self.epoch, self.key = source_id, epoch, key
        self.rng = random.Random(seed)
        self.seq = 0
        self.sent_valid: list[bytes] = []

    def packet(self, seq: int, arms: tuple[float, ...] = (0.0,) * 14, t_send_ns: int = 0, source_id: int | None = None,
               epoch: int | None = None, key: bytes | None = None, plain: bool = False) -> bytes:
        p = CommandPacket(int(ALL_VALID), self.source_id if source_id is None else source_id,
                          self.epoch if epoch is None else epoch, seq, t_send_ns, (0.0, 0.0, 0.0, 0.74), arms)
        return encode(p, None if plain else key or self.key)

    def valid(self, arms: tuple[float, ...] = (0.0,) * 14, t_send_ns: int = 0) -> bytes:
        self.seq += 1
        b = self.packet(self.seq, arms, t_send_ns)
        self.sent_valid.append(b)
        return b

    def retag(self, b: bytes) -> bytes:
        """The holder's tag over a changed body, so only the change under test remains."""
        return b[:124] + tag(b[:124], self.key)

    def reason_for(self, b: bytes) -> RejectReason:
        """What the robot must answer to this would-be-next packet of the holder, if it is not valid."""
        r = decode(b)
        if isinstance(r, RejectReason):
            return r
        if (r.source_id, r.lease_epoch) != (self.source_id, self.epoch):
            return RejectReason.NOT_OWNER
        assert not authentic(b, self.key), "the corruption left a valid packet"
        return RejectReason.MAC

    def malformed(self) -> tuple[bytes, RejectReason]:
        r = self.rng
        kind = r.randrange(0, 12)
        good = self.packet(self.seq + 1)  # a would-be-next packet, so only the corruption under test can reject it
        if kind == 0:  # wrong length, random content
            n = r.randrange(0, 300)
            n = n if n != PACKET_SIZE else 127
            return r.randbytes(n), RejectReason.LENGTH
        if kind == 1:  # random bytes of the right length (magic forced wrong)
            b = bytearray(r.randbytes(PACKET_SIZE))
            b[0] = ord("X")
            return bytes(b), RejectReason.MAGIC
        if kind == 2:
            version = r.choice([0, *range(3, 256)])
            return self.retag(bytes([good[0], good[1], version]) + good[3:]), RejectReason.VERSION
        if kind in (3, 4):  # one or more bit flips after the version byte
            b = bytearray(good)
            bits: set[int] = set()
            k = r.randrange(1, 4)
            while len(bits) < k:  # distinct bits: flipping one twice would undo it
                bits.add(r.randrange(24, PACKET_SIZE * 8))
            for bit in bits:
                b[bit // 8] ^= 1 << (bit % 8)
            return bytes(b), self.reason_for(bytes(b))
        if kind == 5:
            b = bytearray(good)
            b[3] |= r.choice([0x40, 0x80, 0xC0])
            return self.retag(bytes(b)), RejectReason.FLAGS
        if kind == 6:
            off = r.choice([20, 24, 28, 32, 36 + 4 * r.randrange(0, 14), 120])
            val = r.choice([math.nan, math.inf, -math.inf])
            return self.retag(good[:off] + struct.pack("<f", val) + good[off + 4:]), RejectReason.NONFINITE
        if kind == 7 and self.sent_valid:  # replay of an earlier accepted packet
            return r.choice(self.sent_valid), RejectReason.STALE_SEQ
        if kind == 8:  # someone else, or a stale epoch
            if r.random() < 0.5:
                return self.packet(self.seq + 1, source_id=self.source_id + 1), RejectReason.NOT_OWNER
            return self.packet(self.seq + 1, epoch=(self.epoch + 1) % 65536), RejectReason.NOT_OWNER
        if kind == 9:  # the holder's id and epoch in a plain v1 packet: anyone can make one
            b = self.packet(self.seq + 1 + r.randrange(0, 2**31 - 1), plain=True)
            if r.random() < 0.5:  # ... and one damaged on the way, which the CRC catches first
                return b[:124] + bytes(4), RejectReason.CRC
            return b, RejectReason.UNAUTHENTICATED
        if kind == 10:  # the holder's id and epoch, far ahead, tagged with a guessed secret
            return self.packet(self.seq + r.randrange(1, 2**31), key=r.randbytes(16)), RejectReason.MAC
        b = bytearray(good)  # a burst of zeros over the end
        start = r.randrange(4, 120)
        b[start:] = bytes(PACKET_SIZE - start)
        return bytes(b), self.reason_for(bytes(b))

    def stream(self, n_malformed: int, per_valid: int = 2) -> Iterator[tuple[bytes, RejectReason | None]]:
        """Valid packets with `per_valid` malformed ones after each, sometimes in bursts of 20."""
        k = 0
        while k < n_malformed:
            yield self.valid(), None
            burst = 20 if self.rng.random() < 0.02 else per_valid
            for _ in range(min(burst, n_malformed - k)):
                yield self.malformed()
                k += 1
