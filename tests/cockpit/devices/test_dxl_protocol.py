"""Protocol 2.0 framing against the e-Manual's worked examples, and the wire-time model."""

from __future__ import annotations

import random
import struct

import pytest

from homie_cockpit.devices.dynamixel import control_table as ct
from homie_cockpit.devices.dynamixel import protocol as p
from homie_cockpit.devices.dynamixel.wire import Segment, WireConfig, schedule


def test_crc_is_crc16_buypass():
    assert p.crc16(b"123456789") == 0xFEE8


@pytest.mark.parametrize(
    "packet, expected",
    [
        (p.instruction(1, p.PING), "ff ff fd 00 01 03 00 01 19 4e"),
        (p.instruction(1, p.READ, struct.pack("<HH", 132, 4)), "ff ff fd 00 01 07 00 02 84 00 04 00 1d 15"),
        (p.instruction(p.BROADCAST_ID, p.SYNC_READ, struct.pack("<HH", 132, 4) + bytes([1, 2])),
         "ff ff fd 00 fe 09 00 82 84 00 04 00 01 02 ce fa"),
        (p.instruction(p.BROADCAST_ID, p.FAST_SYNC_READ, struct.pack("<HH", 132, 4) + bytes([3, 7, 4])),
         "ff ff fd 00 fe 0a 00 8a 84 00 04 00 03 07 04 20 f2"),
        (p.status(1, 0, struct.pack("<HB", 1030, 0x26)), "ff ff fd 00 01 07 00 55 00 06 04 26 65 5d"),
        (p.status(1, 0, struct.pack("<i", 166)), "ff ff fd 00 01 08 00 55 00 a6 00 00 00 8c c0"),
    ],
)
def test_packets_match_the_emanual_examples(packet, expected):
    assert packet.hex(" ") == expected


def test_fast_sync_read_blocks_carry_a_running_crc():
    head = p.fast_sync_header(3, 4)
    assert head.hex(" ") == "ff ff fd 00 fe 19 00 55"
    b1 = p.fast_sync_block(head, 3, 0, struct.pack("<i", 166))
    assert b1[-2:].hex(" ") == "84 08"  # the e-Manual's first block
    b2 = p.fast_sync_block(head + b1, 7, 0, struct.pack("<i", 2079))
    b3 = p.fast_sync_block(head + b1 + b2, 4, 0, struct.pack("<i", 1023))
    whole = head + b1 + b2 + b3
    # the last block's CRC is an ordinary CRC of the whole packet: the host checks only that one
    assert p.crc16(whole[:-2]) == struct.unpack("<H", whole[-2:])[0]
    assert len(whole) == 7 + (1 + 3 * (4 + 4))


def test_stuffing_inserts_fd_after_the_header_pattern_and_round_trips():
    pkt = p.status(1, 0, struct.pack("<i", 0x00FDFFFF))  # data bytes FF FF FD 00
    assert b"\xff\xff\xfd\xfd\x00" in pkt
    assert struct.unpack_from("<H", pkt, 5)[0] == 4 + 4 + 1  # LEN counts the stuffed byte
    (parsed,) = p.PacketParser().feed(pkt)
    assert parsed.crc_ok and parsed.params == b"\x00\xff\xff\xfd\x00"
    rng = random.Random(7)
    for _ in range(2000):
        payload = bytes(rng.choice((0xFF, 0xFD, 0x00, rng.randrange(256))) for _ in range(rng.randrange(1, 30)))
        stuffed = p.stuff(payload)
        # every FF FF FD inside is followed by the stuffed FD, so it never reads as a header
        hits = [i for i in range(len(stuffed) - 2) if stuffed[i : i + 3] == b"\xff\xff\xfd"]
        assert all(stuffed[i + 3 : i + 4] == b"\xfd" for i in hits)
        assert p.unstuff(stuffed) == payload


def test_parser_resynchronises_on_noise_split_reads_and_bad_crc():
    good = p.instruction(3, p.READ, struct.pack("<HH", 132, 4))
    bad = bytearray(p.instruction(4, p.PING))
    bad[-1] ^= 0x01
    stream = b"\x00\xff\xff\x17" + good + bytes(bad) + b"\xff\xff\xfd\xfd" + good
    parser = p.PacketParser()
    out = []
    for i in range(0, len(stream), 5):  # arrives in small pieces
        out += parser.feed(stream[i : i + 5])
    assert [(q.dxl_id, q.inst, q.crc_ok) for q in out] == [(3, p.READ, True), (4, p.PING, False), (3, p.READ, True)]
    assert out[0].params == struct.pack("<HH", 132, 4) and out[0].wire_len == len(good)


def test_control_table_access_rules():
    t = ct.ControlTable()
    assert t.get("model_number") == 1200 and t.get("return_delay_time") == 250 and t.get("baud_rate") == 1
    assert t.write(0, b"\x01\x00") == p.ERR_ACCESS  # read-only
    assert t.write(200, b"\x01") == p.ERR_ACCESS  # undefined
    assert t.write(8, b"\x09") == p.ERR_DATA_RANGE  # baud code 9 does not exist
    assert t.write(117, b"\x01") == p.ERR_DATA_LENGTH  # the middle of Goal Position
    assert t.write(9, b"\x00") == p.ERR_NONE and t.get("return_delay_time") == 0
    assert t.write(64, b"\x01") == p.ERR_NONE
    assert t.write(9, b"\x05") == p.ERR_ACCESS  # EEPROM locked while torque is on
    assert t.read(132, 4) == (p.ERR_NONE, b"\x00" * 4) and t.read(145, 4)[0] == p.ERR_ACCESS


def test_wire_schedule_charges_baud_delay_and_latency_timer():
    wire = WireConfig(latency_timer_ms=1.0)
    replies = [Segment(bytes(15), 0.0) for _ in range(14)]  # a 14-servo Sync Read of 4 bytes
    out = schedule(wire, 1_000_000, t_instruction=0.0, instruction_len=28, segments=replies, epoch=0.0)
    assert sum(len(b) for _, b in out) == 210
    # bytes on the wire end at (28 + 210) * 10 µs = 2.38 ms; the last partial USB packet waits for the tick at 3 ms
    assert out[-1][0] == pytest.approx(0.003)
    assert all(len(b) <= 62 for _, b in out)  # one USB packet carries at most 62 serial bytes
    # a packet goes early only when full; anything less waits for a tick of the timer
    assert all(len(b) == 62 or t * 1000 == pytest.approx(round(t * 1000)) for t, b in out)
    assert [t for t, _ in out] == sorted(t for t, _ in out)
    # without the latency timer the reply lands when its last byte does, after each servo's delay
    out = schedule(WireConfig(0.0), 1_000_000, 0.0, 28, [Segment(bytes(15), 500e-6)] * 14)
    assert out[-1][0] == pytest.approx(2.38e-3 + 14 * 500e-6)
