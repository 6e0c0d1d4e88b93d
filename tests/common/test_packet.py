"""The command packet codec against docs/protocol.md: plain v1 and authenticated v2."""

import math
import struct
import zlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from homie_common.packet import (
    ALL_VALID,
    PACKET_SIZE,
    CommandPacket,
    Flag,
    VERSION_AUTH,
    RejectReason,
    authentic,
    decode,
    encode,
)

f32 = st.floats(width=32, allow_nan=False, allow_infinity=False)
u16 = st.integers(0, 0xFFFF)
packets = st.builds(
    CommandPacket,
    flags=st.integers(0, 0b0011_1111),
    source_id=u16,
    lease_epoch=u16,
    seq=st.integers(0, 0xFFFFFFFF),
    t_send_ns=st.integers(0, 2**64 - 1),
    loco=st.tuples(*[f32] * 4),
    arms=st.tuples(*[f32] * 14),
    hands=st.tuples(*[u16] * 14),
    waist_yaw=f32,
)


def sample_packet(**kw) -> CommandPacket:
    base = dict(
        flags=int(ALL_VALID),
        source_id=7,
        lease_epoch=3,
        seq=42,
        t_send_ns=1_700_000_000_000_000_000,
        loco=(0.5, 0.0, -0.25, 0.74),
        arms=tuple(0.1 * i for i in range(14)),
        hands=tuple(range(0, 65535, 65535 // 14))[:14],
        waist_yaw=0.125,
    )
    base.update(kw)
    return CommandPacket(**base)


def resign(body: bytes) -> bytes:
    """Recompute the CRC so that only the corruption under test remains."""
    return body[:124] + struct.pack("<I", zlib.crc32(body[:124]))


def test_layout_matches_protocol_offsets():
    b = encode(sample_packet())
    assert len(b) == PACKET_SIZE
    assert b[0:2] == b"HM" and b[2] == 1 and b[3] == int(ALL_VALID)
    assert struct.unpack_from("<HHIQ", b, 4) == (7, 3, 42, 1_700_000_000_000_000_000)
    assert struct.unpack_from("<4f", b, 20) == (0.5, 0.0, -0.25, pytest.approx(0.74, abs=1e-7))
    assert struct.unpack_from("<f", b, 36)[0] == 0.0 and struct.unpack_from("<f", b, 88)[0] == pytest.approx(1.3)
    assert struct.unpack_from("<14H", b, 92) == sample_packet().hands
    assert struct.unpack_from("<f", b, 120)[0] == 0.125
    assert struct.unpack_from("<I", b, 124)[0] == zlib.crc32(b[:124])


@given(packets)
def test_round_trip_of_any_valid_packet(p):
    q = decode(encode(p))
    assert isinstance(q, CommandPacket)
    assert q == p  # float32 inputs survive exactly


@settings(max_examples=25)
@given(packets)
def test_every_single_bit_flip_is_rejected(p):
    good = encode(p)
    for bit in range(PACKET_SIZE * 8):
        bad = bytearray(good)
        bad[bit // 8] ^= 1 << (bit % 8)
        assert isinstance(decode(bytes(bad)), RejectReason), f"bit {bit} flip accepted"


@given(st.binary(min_size=0, max_size=400))
def test_random_bytes_of_any_length_never_raise(data):
    r = decode(data)
    assert isinstance(r, (CommandPacket, RejectReason))
    if len(data) != PACKET_SIZE:
        assert r is RejectReason.LENGTH


@given(st.binary(min_size=122, max_size=122))
def test_random_bodies_with_valid_header_and_crc_never_raise(tail):
    data = resign(b"HM\x01" + tail[:1] + tail[1:] + b"\0\0\0\0")
    assert isinstance(decode(data), (CommandPacket, RejectReason))


@pytest.mark.parametrize(
    "mutate, reason",
    [
        (lambda b: b[:-1], RejectReason.LENGTH),
        (lambda b: b + b"\0", RejectReason.LENGTH),
        (lambda b: resign(b"XM" + b[2:]), RejectReason.MAGIC),
        (lambda b: resign(b[:2] + b"\x03" + b[3:]), RejectReason.VERSION),
        (lambda b: resign(b[:2] + b"\x00" + b[3:]), RejectReason.VERSION),
        (lambda b: b[:124] + bytes(4), RejectReason.CRC),
        (lambda b: resign(b[:3] + bytes([b[3] | 0x40]) + b[4:]), RejectReason.FLAGS),
        (lambda b: resign(b[:3] + bytes([b[3] | 0x80]) + b[4:]), RejectReason.FLAGS),
        (lambda b: resign(b[:20] + struct.pack("<f", math.nan) + b[24:]), RejectReason.NONFINITE),
        (lambda b: resign(b[:60] + struct.pack("<f", math.inf) + b[64:]), RejectReason.NONFINITE),
        (lambda b: resign(b[:120] + struct.pack("<f", -math.inf) + b[124:]), RejectReason.NONFINITE),
    ],
)
def test_each_reason_class(mutate, reason):
    assert decode(mutate(encode(sample_packet()))) is reason


def test_decode_accepts_memoryview_and_bytearray():
    b = encode(sample_packet())
    assert isinstance(decode(b), CommandPacket)
    assert decode(memoryview(b)) == decode(bytearray(b)) == decode(b)


@pytest.mark.parametrize(
    "bad",
    [
        dict(flags=0x40),
        dict(loco=(math.nan, 0, 0, 0.74)),
        dict(arms=(math.inf,) + (0.0,) * 13),
        dict(arms=(0.0,) * 13),
        dict(hands=(70000,) + (0,) * 13),
        dict(source_id=-1),
        dict(waist_yaw=1e300),
    ],
)
def test_encode_refuses_what_the_robot_would_reject(bad):
    with pytest.raises(ValueError):
        encode(sample_packet(**bad))


def test_seq_wraps_at_32_bits():
    assert decode(encode(sample_packet(seq=2**32 + 5))).seq == 5


def test_flag_helper():
    p = sample_packet(flags=int(Flag.ESTOP | Flag.ARMS_VALID))
    assert p.has(Flag.ESTOP) and p.has(Flag.ARMS_VALID) and not p.has(Flag.LOCO_VALID)


KEY = bytes(range(16))


@given(packets)
@settings(max_examples=200)
def test_v2_roundtrip_carries_the_tag_of_its_key(p):
    b = encode(p, KEY)
    q = decode(b)
    assert isinstance(q, CommandPacket) and q.version == VERSION_AUTH
    assert (q.source_id, q.lease_epoch, q.seq, q.t_send_ns, q.hands) == (p.source_id, p.lease_epoch, p.seq, p.t_send_ns, p.hands)
    assert authentic(b, KEY)
    assert not authentic(b, bytes(16)) and not authentic(b, None)


@given(st.integers(0, PACKET_SIZE * 8 - 1))
def test_any_bit_flipped_in_a_v2_packet_breaks_its_tag(bit):
    b = bytearray(encode(sample_packet(), KEY))
    b[bit // 8] ^= 1 << (bit % 8)
    r = decode(bytes(b))
    # Flips in the header are caught by decode; everywhere else, the tag no longer matches.
    assert isinstance(r, RejectReason) or not authentic(bytes(b), KEY)


def test_a_v1_packet_resigned_as_v2_has_no_valid_tag():
    """Setting the version byte of a CRC packet to 2 does not make it authenticated."""
    b = encode(sample_packet())
    forged = b[:2] + bytes([VERSION_AUTH]) + b[3:]
    assert isinstance(decode(forged), CommandPacket) and not authentic(forged, KEY)
