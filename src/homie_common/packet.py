"""The 128-byte command packet of docs/protocol.md: encode, and a decode that never raises.

The layout is fixed by the wire contract, so it lives in one `struct.Struct`; the last four
bytes are a CRC-32 (version 1, plain) or a tag keyed by the lease secret (version 2,
authenticated). A CRC only catches accidents: anyone who reads a state message knows the
holder's id and epoch and can forge a v1 packet that passes. The v2 tag can be made only
with the secret the robot answered the holder's acquire with, so a packet from anyone else
is refused even on a UDP link that no TLS protects. `decode` checks the reasons in the
order docs/protocol.md lists them and returns the first that applies, so a counter per
reason tells an operator exactly what arrives broken; the tag needs the receiver's lease
secret and is checked by `authentic`.
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import struct
import zlib
from dataclasses import dataclass

PACKET_SIZE = 128
MAGIC = b"HM"
VERSION = 1  # plain: CRC-32 of the body
VERSION_AUTH = 2  # authenticated: a 32-bit keyed BLAKE2s tag of the body in the CRC's place
TAG_PERSON = b"homiecmd"  # BLAKE2s personalization: this key's tags are for command packets only

N_LOCO = 4
N_ARMS = 14
N_HANDS = 14
HAND_MAX = 65535

# Everything up to the CRC (or tag), then the CRC (or tag) itself.
_BODY = struct.Struct("<2sBBHHIQ4f14f14Hf")
_CRC = struct.Struct("<I")
_BODY_SIZE = _BODY.size  # 124
assert _BODY_SIZE + _CRC.size == PACKET_SIZE

# Index ranges of the unpacked body tuple.
_LOCO = slice(7, 11)
_ARMS = slice(11, 25)
_HANDS = slice(25, 39)
_WAIST = 39
_FLOATS = slice(7, 25)  # loco and arms, contiguous


class Flag(enum.IntFlag):
    ESTOP = 1 << 0
    LOCO_VALID = 1 << 1
    ARMS_VALID = 1 << 2
    HANDS_VALID = 1 << 3
    WAIST_VALID = 1 << 4
    SOURCE_AUTO = 1 << 5


RESERVED_FLAGS = 0b1100_0000
ALL_VALID = Flag.LOCO_VALID | Flag.ARMS_VALID | Flag.HANDS_VALID | Flag.WAIST_VALID


class RejectReason(enum.StrEnum):
    """Why a packet was refused; the values are the counter names in the robot state."""

    LENGTH = "length"
    MAGIC = "magic"
    VERSION = "version"
    CRC = "crc"
    FLAGS = "flags"
    NONFINITE = "nonfinite"
    UNAUTHENTICATED = "unauthenticated"  # a v1 packet where the robot wants v2
    NOT_OWNER = "not_owner"
    MAC = "mac"  # v2 tag not made with the holder's lease secret (a forgery, or corrupted)
    STALE_SEQ = "stale_seq"


@dataclass(slots=True)
class CommandPacket:
    """One decoded command. Units: m/s, rad/s, m, rad; hands normalized to 0..65535."""

    flags: int = 0
    source_id: int = 0
    lease_epoch: int = 0
    seq: int = 0
    t_send_ns: int = 0
    loco: tuple[float, ...] = (0.0,) * N_LOCO  # vx, vy, yaw_rate, height
    arms: tuple[float, ...] = (0.0,) * N_ARMS
    hands: tuple[int, ...] = (0,) * N_HANDS
    waist_yaw: float = 0.0
    version: int = VERSION  # as received; `encode` picks it from whether it is given a key

    def has(self, flag: Flag) -> bool:
        return bool(self.flags & flag)


def tag(body: bytes, key: bytes) -> bytes:
    """The v2 tag of a packet body under the lease secret `key`."""
    return hashlib.blake2s(body, digest_size=_CRC.size, key=key, person=TAG_PERSON).digest()


def encode(p: CommandPacket, key: bytes | None = None) -> bytes:
    """Pack a packet: v2, tagged with the lease secret `key`, or v1 with a CRC if there is none.

    Raises ValueError for anything docs/protocol.md has the robot reject. A sender must
    never emit a packet that is invalid by construction, so this is strict where `decode`
    is forgiving.
    """
    if p.flags & RESERVED_FLAGS or not 0 <= p.flags <= 0xFF:
        raise ValueError(f"flags {p.flags:#x}: bits 6-7 are reserved and must be 0")
    if len(p.loco) != N_LOCO or len(p.arms) != N_ARMS or len(p.hands) != N_HANDS:
        raise ValueError(
            f"need {N_LOCO} loco, {N_ARMS} arm and {N_HANDS} hand values, "
            f"got {len(p.loco)}, {len(p.arms)}, {len(p.hands)}"
        )
    total = sum(p.loco) + sum(p.arms) + p.waist_yaw
    if total - total != 0.0:
        raise ValueError("command values must be finite float32 (no NaN or infinity)")
    try:
        body = _BODY.pack(
            MAGIC,
            VERSION if key is None else VERSION_AUTH,
            p.flags,
            p.source_id,
            p.lease_epoch,
            p.seq & 0xFFFFFFFF,
            p.t_send_ns,
            *p.loco,
            *p.arms,
            *p.hands,
            p.waist_yaw,
        )
    except (struct.error, OverflowError) as exc:
        raise ValueError(f"field out of range for its wire type: {exc}") from exc
    return body + (_CRC.pack(zlib.crc32(body)) if key is None else tag(body, key))


def authentic(data: bytes, key: bytes | None) -> bool:
    """True if `data`, a v2 packet `decode` accepted, carries the tag of lease secret `key`."""
    return key is not None and hmac.compare_digest(tag(data[:_BODY_SIZE], key), data[_BODY_SIZE:PACKET_SIZE])


def decode(data: bytes | bytearray | memoryview) -> CommandPacket | RejectReason:
    """Return the packet, or the first reason (docs/protocol.md order) it must be rejected.

    Never raises, whatever the bytes: only length, magic, version, CRC (v1), reserved flags
    and finiteness are judged here; the v2 tag, sequence and lease need the receiver's state.
    """
    if len(data) != PACKET_SIZE:
        return RejectReason.LENGTH
    data = bytes(data)
    if data[0:2] != MAGIC:
        return RejectReason.MAGIC
    version = data[2]
    if version not in (VERSION, VERSION_AUTH):
        return RejectReason.VERSION
    if version == VERSION and zlib.crc32(data[:_BODY_SIZE]) != _CRC.unpack_from(data, _BODY_SIZE)[0]:
        return RejectReason.CRC
    if data[3] & RESERVED_FLAGS:
        return RejectReason.FLAGS
    f = _BODY.unpack_from(data)
    # The sum of finite float32 values is finite in float64; any NaN or inf poisons it.
    total = sum(f[_FLOATS]) + f[_WAIST]
    if total - total != 0.0:
        return RejectReason.NONFINITE
    return CommandPacket(f[2], f[3], f[4], f[5], f[6], f[_LOCO], f[_ARMS], f[_HANDS], f[_WAIST], version)
