"""Boards on real ptys read with pyserial: rates, corruption on the line, a board unplugged."""

from __future__ import annotations

import time

import pytest

from homie_cockpit.devices.boards.emulator import BoardEmulator, BoardSpec
from homie_cockpit.devices.boards.framing import TYPE_LEFT_GLOVE, TYPE_PEDALS
from homie_cockpit.devices.boards.reader import BoardConfig, BoardReader
from tests.timing import scaled

GLOVE = ((TYPE_LEFT_GLOVE, 30),)


def counting(t: float) -> list[int]:
    """A payload that says when it was made: a corrupted frame that got through would not match."""
    ms = int(t * 1000) & 0xFFFF
    return [ms] + [(ms * 7 + k) & 0xFFFF for k in range(1, 15)]


def matches(values) -> bool:
    return all(values[k] == (values[0] * 7 + k) & 0xFFFF for k in range(1, 15))


def wait_until(cond, timeout: float = 5.0) -> bool:
    end = time.monotonic() + scaled(timeout)
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return False


@pytest.fixture
def boards():
    started: list = []

    def make(*specs: BoardSpec) -> BoardEmulator:
        emu = BoardEmulator(specs).start()
        started.append(emu)
        return emu

    yield make
    for emu in started:
        emu.stop()


@pytest.fixture
def readers():
    started: list[BoardReader] = []

    def make(config: BoardConfig, on_frame=None) -> BoardReader:
        r = BoardReader(config, on_frame).start()
        started.append(r)
        return r

    yield make
    for r in started:
        r.stop()


def test_glove_frames_arrive_intact_through_pyserial(boards, readers):
    emu = boards(BoardSpec("glove", TYPE_LEFT_GLOVE, 300.0, counting))
    seen = []
    r = readers(BoardConfig(emu.paths()["glove"], "glove", lengths=GLOVE), lambda fr, t: seen.append(fr))
    assert wait_until(lambda: len(seen) >= 100)
    assert r.healthy() and r.status()["state"] == "ok"
    assert all(matches(fr.values) for fr in seen)
    assert r.decoder.stats.garbage_bytes == 0 and sum(r.decoder.stats.dropped.values()) == 0
    assert r.status()["rate_hz"] > 0


def test_flipped_bits_and_garbage_are_dropped_counted_and_never_passed_on(boards, readers):
    emu = boards(BoardSpec("glove", TYPE_LEFT_GLOVE, 400.0, counting, flip_every=7, garbage_every=5, seed=3))
    seen = []
    r = readers(BoardConfig(emu.paths()["glove"], "glove", lengths=GLOVE), lambda fr, t: seen.append(fr))
    assert wait_until(lambda: len(seen) >= 300, timeout=10)
    s = r.decoder.stats
    assert all(matches(fr.values) for fr in seen), "a corrupted frame reached the host"
    assert s.lost >= 10 and sum(s.dropped.values()) >= 5 and s.garbage_bytes > 0
    # Every 7th frame is flipped: the frames lost are a seventh of all sent, plus any the pty
    # had no room for while this busy machine kept the reader waiting.
    total = s.frames + s.lost
    overflows = emu.board("glove").overflows
    assert total / 7 - 3 <= s.lost <= total / 7 + 3 + 2 * overflows, (s.as_dict(), overflows)


def test_a_board_that_disappears_is_lost_then_reopened_when_it_returns(boards, readers, tmp_path):
    link = str(tmp_path / "pedals")
    spec = BoardSpec("pedals", TYPE_PEDALS, 500.0, lambda t: [1750, 1750, 1750, 0, 0], link=link)
    first = boards(spec)
    r = readers(BoardConfig(link, "pedals", lengths=((TYPE_PEDALS, 10),), reopen_every_s=0.1))
    assert wait_until(r.healthy)
    first.stop()  # unplugged: the pty closes, the host reads EIO
    assert wait_until(lambda: r.status()["state"] == "lost")
    assert not r.healthy() and r.error and r.losses == 1
    boards(spec)  # plugged back in, under the same stable name
    assert wait_until(r.healthy)
    assert r.opens >= 2 and r.status()["state"] == "ok"


def test_a_board_that_stops_streaming_goes_stale(boards, readers):
    emu = boards(BoardSpec("glove", TYPE_LEFT_GLOVE, 300.0, counting))
    r = readers(BoardConfig(emu.paths()["glove"], "glove", lengths=GLOVE, stale_after_s=0.05))
    assert wait_until(r.healthy)
    emu.pause("glove")  # the board hangs: the port stays open, nothing comes
    assert wait_until(lambda: not r.healthy())
    assert r.status()["state"] == "stale"
    emu.pause("glove", False)
    assert wait_until(r.healthy)


def test_a_missing_port_reports_why_and_keeps_trying(readers, tmp_path):
    r = readers(BoardConfig(str(tmp_path / "nothing"), "glove", reopen_every_s=0.05))
    assert wait_until(lambda: r.status()["state"] == "lost")
    assert "cannot open" in r.error and not r.healthy()


def test_swapped_glove_ports_are_named_and_never_used(boards, readers):
    from homie_cockpit.devices.boards.framing import TYPE_RIGHT_GLOVE

    emu = boards(BoardSpec("right", TYPE_RIGHT_GLOVE, 300.0, counting))
    r = readers(BoardConfig(emu.paths()["right"], "left glove", lengths=GLOVE))  # the left glove's reader
    assert wait_until(lambda: r.foreign_frames > 10)
    assert r.latest() is None and not r.healthy()
    assert "sends right glove frames, not left glove ones: ports swapped?" in r.status()["error"]


def test_a_line_of_noise_is_reported_as_a_likely_wrong_baud(boards, readers):
    emu = boards(BoardSpec("glove", TYPE_LEFT_GLOVE, 400.0, counting, flip_every=1, garbage_every=1, seed=9))
    r = readers(BoardConfig(emu.paths()["glove"], "glove", lengths=GLOVE, noise_alarm_bytes=500))
    assert wait_until(lambda: r.error is not None)
    assert "no valid frame" in r.error and "wrong baud (reading at 921600)" in r.error
    assert r.latest() is None and not r.healthy() and r.decoder.stats.garbage_bytes >= 500
