"""The glove/pedal framing: exact bytes, and a decoder that drops bad frames and resyncs."""

from __future__ import annotations

import struct

from hypothesis import given, settings
from hypothesis import strategies as st

from homie_cockpit.devices.boards import framing as f

GLOVE_LENGTHS = {f.TYPE_LEFT_GLOVE: 30, f.TYPE_RIGHT_GLOVE: 30, f.TYPE_PEDALS: 10}


def glove(seq: int, base: int = 1000) -> bytes:
    return f.encode(f.TYPE_LEFT_GLOVE, seq, [base + seq + k for k in range(15)])


def test_crc_check_value_and_frame_bytes():
    assert f.crc16(b"123456789") == 0x29B1
    frame = f.encode(f.TYPE_PEDALS, 7, [1750, 2048, 2350, 1, 0])
    assert len(frame) == 17 and len(glove(0)) == 37  # docs/devices.md §4.2
    assert frame[:5] == bytes([0xA5, 0x5A, 0x10, 7, 10])
    assert frame[5:15] == struct.pack("<5H", 1750, 2048, 2350, 1, 0)
    assert struct.unpack("<H", frame[15:])[0] == f.crc16(frame[2:15])


def test_frames_split_anywhere_decode_the_same():
    stream = b"".join(glove(s) for s in range(10))
    for chunk in (1, 2, 3, 5, 36, 37, 38, 100):
        d = f.FrameDecoder(GLOVE_LENGTHS)
        frames = [fr for k in range(0, len(stream), chunk) for fr in d.feed(stream[k:k + chunk])]
        assert [fr.seq for fr in frames] == list(range(10))
        assert frames[3].values == tuple(1003 + k for k in range(15))
        assert d.stats.garbage_bytes == 0 and d.stats.lost == 0


def test_every_single_bit_flip_is_rejected_and_the_next_frame_decodes():
    before, victim, after = glove(1), glove(2), glove(3)
    for bit in range(len(victim) * 8):
        bad = bytearray(victim)
        bad[bit // 8] ^= 1 << (bit % 8)
        d = f.FrameDecoder(GLOVE_LENGTHS)
        frames = d.feed(before + bytes(bad) + after)
        assert [fr.seq for fr in frames] == [1, 3], f"bit {bit}"
        assert d.stats.lost == 1, f"bit {bit}: the gap in seq counts the lost frame"
        s = d.stats
        # A flipped sync byte leaves nothing to judge (skipped as garbage); anything else is a bad frame.
        assert bit < 16 or sum(s.dropped.values()) >= 1, f"bit {bit}: {s}"
        assert s.garbage_bytes >= 1


def test_garbage_with_fake_syncs_is_skipped_and_counted():
    d = f.FrameDecoder(GLOVE_LENGTHS)
    junk = b"\x00\xa5\x5a\x01\x00\x1e\x13\x37" + b"\xa5\x5a\xff" + b"hello"  # a fake glove header too
    frames = d.feed(glove(1) + junk + glove(2) + b"\xa5" + b"\x5a\x01\x05\x3f" + glove(3))
    assert [fr.seq for fr in frames] == [1, 2, 3]
    assert d.stats.dropped["length"] >= 1  # len 0x3f is odd and too long for a glove
    assert d.stats.garbage_bytes >= len(junk)
    assert d.stats.lost == 0


def test_wrong_length_for_a_known_type_and_oversize_are_length_drops():
    d = f.FrameDecoder(GLOVE_LENGTHS)
    wrong = f.encode(f.TYPE_PEDALS, 0, [1] * 15)  # a valid CRC, but a pedal frame never has 30 bytes
    assert d.feed(wrong + glove(5)) and d.stats.dropped["length"] == 1
    assert f.FrameDecoder().feed(f.encode(0x33, 0, [1] * 4))[0].values == (1, 1, 1, 1)  # unknown types pass


def test_seq_gaps_count_lost_frames_across_the_wrap():
    d = f.FrameDecoder(GLOVE_LENGTHS)
    seqs = [250, 251, 253, 255, 0, 4, 4]
    d.feed(b"".join(glove(s) for s in seqs))
    assert d.stats.frames == 7 and d.stats.lost == 1 + 1 + 3  # 252, 254, 1-3; the repeated 4 is not a gap


def test_partial_frame_is_kept_and_reset_forgets_it():
    d = f.FrameDecoder(GLOVE_LENGTHS)
    frame = glove(9)
    assert d.feed(frame[:20]) == []
    assert [fr.seq for fr in d.feed(frame[20:])] == [9]
    d.feed(frame[:20])
    d.reset()
    assert d.feed(frame[20:]) == [] and d.feed(glove(10))[0].seq == 10


@settings(max_examples=150, deadline=None)
@given(st.lists(st.binary(max_size=50), min_size=6, max_size=6))
def test_any_garbage_between_frames_never_costs_an_intact_frame(junks):
    """Garbage (random bytes) between intact frames: every intact frame comes out, in order."""
    d = f.FrameDecoder(GLOVE_LENGTHS)
    stream = b"".join(j + glove(s) for s, j in enumerate(junks[:5])) + junks[5]
    frames = d.feed(stream) + d.feed(glove(5))
    got = [fr.seq for fr in frames if fr.values == tuple(1000 + fr.seq + k for k in range(15))]
    assert got == [0, 1, 2, 3, 4, 5]
    assert len(frames) == 6


@settings(max_examples=150, deadline=None)
@given(st.dictionaries(st.integers(0, 38), st.integers(0, 37 * 8 - 1), max_size=12), st.integers(1, 40))
def test_bit_flips_anywhere_in_a_stream_lose_exactly_the_flipped_frames(flips, chunk):
    """40 frames, one bit flipped in some of them, fed in chunks: the rest decode, the gaps count."""
    frames = [bytearray(glove(s)) for s in range(40)]
    for k, bit in flips.items():
        frames[k][bit // 8] ^= 1 << (bit % 8)
    stream = b"".join(frames)
    d = f.FrameDecoder(GLOVE_LENGTHS)
    out = [fr for i in range(0, len(stream), chunk) for fr in d.feed(stream[i:i + chunk])]
    assert [fr.seq for fr in out] == [s for s in range(40) if s not in flips]
    first = min(s for s in range(40) if s not in flips)
    assert d.stats.lost == sum(1 for k in flips if k > first)  # frames lost before the first one leave no gap
