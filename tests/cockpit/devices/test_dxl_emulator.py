"""The emulated servo chain answers the real dynamixel-sdk client as 14 XL330s would."""

from __future__ import annotations

import os
import select
import struct
import time
import tty

import pytest
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, GroupSyncRead

from homie_cockpit.devices.dynamixel import protocol as p
from homie_cockpit.devices.dynamixel.emulator import EmulatorConfig, EmulatorProcess
from homie_cockpit.devices.dynamixel.motion import fixed_counts

# Present Positions chosen to exercise the wire: FF FF FD inside the data (stuffing), negative
# (signed int32), multi-turn, and ordinary values.
STUFFED = 0x00FDFFFF  # little-endian bytes FF FF FD 00
COUNTS = [STUFFED, -77, 2048, 70000, -0x0200FF03, 0, 4095, 1, -1, 12345, 0x7FFFFFFF, -4096, 3000, 100]


def signed(v: int) -> int:
    return v - (1 << 32) if v & 0x80000000 else v


@pytest.fixture
def chain(make_emulator, sdk_port):
    emu = make_emulator(EmulatorConfig.chain(14), fixed_counts(COUNTS))
    port, ph = sdk_port(emu.path)
    return emu, port, ph


def test_ping_and_model_number_of_all_14(chain):
    _emu, port, ph = chain
    for i in range(1, 15):
        assert ph.ping(port, i) == (1200, COMM_SUCCESS, 0)
        assert ph.read2ByteTxRx(port, i, 0) == (1200, COMM_SUCCESS, 0)
        assert ph.read1ByteTxRx(port, i, 6) == (52, COMM_SUCCESS, 0)
    assert ph.ping(port, 15)[1] == COMM_RX_TIMEOUT


def test_broadcast_ping_gets_every_servo_in_id_order(chain):
    _emu, port, ph = chain
    found, res = ph.broadcastPing(port)
    assert res == COMM_SUCCESS
    assert list(found) == list(range(1, 15)) and all(v == [1200, 52] for v in found.values())


def test_read_present_position_signed_and_stuffed(chain):
    _emu, port, ph = chain
    assert ph.read4ByteTxRx(port, 1, 132) == (STUFFED, COMM_SUCCESS, 0)
    v, res, _ = ph.read4ByteTxRx(port, 2, 132)
    assert res == COMM_SUCCESS and signed(v) == -77


@pytest.mark.parametrize("fast", [False, True], ids=["sync-read", "fast-sync-read"])
def test_group_read_of_all_14(chain, fast):
    _emu, port, ph = chain
    g = GroupSyncRead(port, ph, 132, 4)
    for i in range(1, 15):
        assert g.addParam(i)
    for _ in range(20):
        assert (g.fastSyncRead() if fast else g.txRxPacket()) == COMM_SUCCESS
        assert [signed(g.getData(i, 132, 4)) for i in range(1, 15)] == COUNTS


def test_stuffing_is_on_the_wire(make_emulator):
    """Raw bytes from the pty: a Read reply is stuffed, the Fast Sync Read reply is not."""
    emu = make_emulator(EmulatorConfig.chain(2, check_baud=False), fixed_counts([STUFFED, STUFFED]))
    fd = os.open(emu.path, os.O_RDWR | os.O_NOCTTY)
    try:
        tty.setraw(fd)

        def ask(pkt: bytes, n: int) -> bytes:
            os.write(fd, pkt)
            got = b""
            while len(got) < n and select.select([fd], [], [], 1.0)[0]:
                got += os.read(fd, 256)
            return got

        reply = ask(p.instruction(1, p.READ, struct.pack("<HH", 132, 4)), 16)
        assert reply == p.status(1, 0, struct.pack("<i", STUFFED)) and b"\xff\xff\xfd\xfd" in reply[7:]
        fast = ask(p.instruction(p.BROADCAST_ID, p.FAST_SYNC_READ, struct.pack("<HH", 132, 4) + b"\x01\x02"), 7 + 17)
        assert len(fast) == 7 + 1 + 2 * 8 and fast.count(b"\xff\xff\xfd\x00") == 3  # header + 2 raw copies
    finally:
        os.close(fd)


def test_write_then_read_back(chain):
    _emu, port, ph = chain
    assert ph.write1ByteTxRx(port, 3, 65, 1) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 3, 65) == (1, COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 3, 9, 0) == (COMM_SUCCESS, 0)
    assert ph.read1ByteTxRx(port, 3, 9) == (0, COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 3, 116, (-1000) & 0xFFFFFFFF) == (COMM_SUCCESS, 0)
    v, res, _ = ph.read4ByteTxRx(port, 3, 116)
    assert res == COMM_SUCCESS and signed(v) == -1000
    assert ph.write1ByteTxRx(port, 14, 7, 20) == (COMM_SUCCESS, 0)  # a new ID answers at once
    assert ph.ping(port, 20)[1] == COMM_SUCCESS and ph.ping(port, 14)[1] == COMM_RX_TIMEOUT


def test_error_status_on_bad_writes_and_reads(chain):
    _emu, port, ph = chain
    assert ph.write2ByteTxRx(port, 1, 0, 1) == (COMM_SUCCESS, p.ERR_ACCESS)  # model number is read-only
    assert ph.write1ByteTxRx(port, 1, 8, 9) == (COMM_SUCCESS, p.ERR_DATA_RANGE)  # no baud code 9
    assert ph.write1ByteTxRx(port, 1, 117, 0) == (COMM_SUCCESS, p.ERR_DATA_LENGTH)  # inside Goal Position
    assert ph.read4ByteTxRx(port, 1, 200)[1:] == (COMM_SUCCESS, p.ERR_ACCESS)  # beyond the table
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, 9, 0) == (COMM_SUCCESS, p.ERR_ACCESS)  # EEPROM locked by torque
    assert "Writing or Reading is not available" in ph.getRxPacketError(p.ERR_ACCESS)


def test_silent_servo_never_answers(make_emulator, sdk_port):
    emu = make_emulator(EmulatorConfig.chain(14, silent=[5]))
    port, ph = sdk_port(emu.path)
    assert ph.ping(port, 5)[1] == COMM_RX_TIMEOUT and ph.ping(port, 6)[1] == COMM_SUCCESS
    g = GroupSyncRead(port, ph, 132, 4)
    for i in range(1, 15):
        g.addParam(i)
    assert g.txRxPacket() == COMM_RX_TIMEOUT
    emu.set_silent(5, False)
    assert g.txRxPacket() == COMM_SUCCESS


def test_servos_answer_only_at_their_baud(make_emulator, sdk_port):
    emu = make_emulator(EmulatorConfig.chain(14, baud=1_000_000))
    port, ph = sdk_port(emu.path, 57_600)
    assert emu.line_baud() == 57_600
    assert ph.ping(port, 1)[1] == COMM_RX_TIMEOUT
    assert port.setBaudRate(1_000_000)
    assert ph.ping(port, 1)[1] == COMM_SUCCESS


def test_old_firmware_ignores_fast_sync_read(make_emulator, sdk_port):
    emu = make_emulator(EmulatorConfig.chain(3, firmware=45))
    port, ph = sdk_port(emu.path)
    g = GroupSyncRead(port, ph, 132, 4)
    for i in (1, 2, 3):
        g.addParam(i)
    assert g.txRxPacket() == COMM_SUCCESS
    assert g.fastSyncRead() == COMM_RX_TIMEOUT


def test_wire_model_in_its_own_process_paces_the_stock_sdk(sdk_port):
    """1 Mbps, RDT 0, 1 ms latency timer: the stock SDK reads all 14 through the emulator process.

    The rates (docs/devices.md §1.7: 329 Hz Sync, 496 Hz Fast) are bench/bench_exo.py's. Here: every read
    succeeds, and no read beats the wire: a floor on time that only a missing wire model breaks
    (a slower machine only adds to it)."""
    from homie_cockpit.devices.dynamixel.wire import WireConfig

    n = 40
    on_the_wire = {"sync": 2.38e-3, "fast": 1.48e-3}  # instruction + 14 replies at 10 bits/byte, 1 Mbps
    with EmulatorProcess(EmulatorConfig.chain(14, wire=WireConfig(1.0))) as emu:
        port, ph = sdk_port(emu.path)
        g = GroupSyncRead(port, ph, 132, 4)
        for i in range(1, 15):
            g.addParam(i)
        for name, fn in (("sync", g.txRxPacket), ("fast", g.fastSyncRead)):
            t0 = time.perf_counter()
            results = [fn() for _ in range(n)]
            took = time.perf_counter() - t0
            assert results == [COMM_SUCCESS] * n, (name, results)
            assert took >= n * on_the_wire[name], f"{name}: {n} reads in {took * 1e3:.1f} ms: faster than the bus"
