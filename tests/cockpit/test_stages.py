"""The cockpit's hop-by-hop command figures, and the page's shown-frame log."""

from __future__ import annotations

import pytest

from homie_drive.stages import CommandStages
from homie_cockpit.web.shown import ShownLog
from homie_common.state import CommandEcho, RobotState

MS = 1_000_000
OFFSET = 7 * MS  # the robot's clock runs 7 ms ahead of the cockpit's


def echo_state(seq, t_send, source_id=5, leg=2 * MS):
    """The state a robot would publish for packet `seq`: each leg takes `leg` on the wire."""
    recv = t_send + leg + OFFSET  # robot clock
    cmd = CommandEcho(seq, source_id, t_send, recv, recv + MS // 10, recv + 3 * MS)
    t_state = recv + 4 * MS
    return RobotState(robot="g1a", t_ns=t_state, mode="teleop", cmd=cmd), t_state - OFFSET + leg


def test_stages_join_by_seq_and_correct_the_clock_offset():
    stages = CommandStages(source_id=5)
    for seq in range(20):
        t0 = 10**18 + seq * 4 * MS
        stages.sent(seq, t0, t0 + MS // 2, t0 + MS)
        state, t_arrive = echo_state(seq, t0 + MS)
        stages.on_state(state, t_arrive)
        stages.on_state(state, t_arrive + MS)  # the same echo in a later state: not a new row
    s = stages.summary()
    assert s["n"] == 20 and s["clock_offset_ms"] == pytest.approx(7.0)
    st = s["stages_ms"]
    assert st["sample_to_mapped"]["p50"] == pytest.approx(0.5)
    assert st["mapped_to_sent"]["p50"] == pytest.approx(0.5)
    assert st["sent_to_received"]["p50"] == pytest.approx(2.0)
    assert st["received_to_validated"]["p50"] == pytest.approx(0.1)
    assert st["validated_to_applied"]["p50"] == pytest.approx(2.9)
    assert st["sample_to_applied"]["p50"] == pytest.approx(1 + 2 + 3)


def test_echoes_of_other_sources_or_forgotten_packets_are_ignored():
    stages = CommandStages(source_id=5)
    stages.sent(3, 100 * MS, 101 * MS, 102 * MS)
    stages.on_state(*echo_state(3, 102 * MS, source_id=6))  # another cockpit's packet
    stages.on_state(*echo_state(4, 102 * MS))  # never sent by us
    stages.on_state(*echo_state(3, 999 * MS))  # same seq, other send time: the ring moved on
    assert stages.summary()["n"] == 0


def test_shown_log_pairs_reports_with_pushed_frames_and_counts_bad_ones():
    log = ShownLog()
    base = 10**18
    for seq in range(10):
        log.pushed(seq, base + seq * 33 * MS, base + seq * 33 * MS + 5 * MS, base + seq * 33 * MS + 6 * MS)
        assert log.shown(seq, (base + seq * 33 * MS + 20 * MS) / 1e6)
    assert not log.shown(99, 1.0) and not log.shown("x", 1.0) and not log.shown(3, None)
    s = log.summary()
    assert s["n"] == 10 and log.bad_reports == 3
    assert s["glass_to_shown_ms"]["p50"] == pytest.approx(20, abs=0.1)
    assert s["received_to_shown_ms"]["p50"] == pytest.approx(15, abs=0.1)
    assert s["fps"] == pytest.approx(1000 / 33, abs=0.01)  # by the page's paint times, not the reports' arrival
