"""The NTP-style offset from echoes: exact on a symmetric path, robust to a queued echo."""

import numpy as np
import pytest

from homie_common.clock import OffsetEstimator, ntp_offset

MS = 1_000_000


def test_symmetric_legs_give_the_offset_exactly():
    send = np.arange(5) * 10 * MS
    offset, leg = 3 * MS, 2 * MS
    recv = send + leg + offset
    state = recv + MS
    arrive = state - offset + leg
    assert np.all(ntp_offset(send, recv, state, arrive) == offset)


def test_estimator_median_ignores_a_queued_echo_and_follows_a_new_offset():
    est = OffsetEstimator(window=50, refresh=5)
    for i in range(40):
        late = 40 * MS if i == 7 else 0  # one state waited in a queue on its way back
        est.add(0, 2 * MS + 5 * MS, 3 * MS + 5 * MS, 3 * MS + 2 * MS + late)
    assert est.offset_ns == pytest.approx(5 * MS)
    for _ in range(50):
        est.add(0, 2 * MS - MS, 3 * MS - MS, 3 * MS + 2 * MS)  # the robot's clock stepped to -1 ms
    assert est.offset_ns == pytest.approx(-MS) and len(est) == 50


def test_the_fastest_echo_bounds_an_asymmetric_path():
    # Commands take 0.2 ms, states 1.8 ms (bigger, from a busy process): the median estimate is
    # 0.8 ms off a true offset of 0; the fastest echo's half round trip still contains the truth.
    from homie_common.clock import bounded_offset, round_trip

    send = np.arange(50) * 10 * MS
    recv = send + MS // 5
    state = recv + 5 * MS
    arrive = state + 18 * MS // 10 + (np.arange(50) % 7) * MS // 10  # some states queue longer
    est = np.median(ntp_offset(send, recv, state, arrive))
    assert est == pytest.approx(-0.95 * MS, abs=0.2 * MS)
    off, bound = bounded_offset(send, recv, state, arrive)
    assert abs(off - 0) <= bound and bound == pytest.approx(np.min(round_trip(send, recv, state, arrive)) / 2)
    assert bound > 0.1 * MS  # on this path the offset cannot be told to 0.1 ms, and the probe says so


def test_one_host_one_clock():
    from homie_common.clock import clock_id, same_clock

    assert same_clock(clock_id()) == bool(clock_id()) and not same_clock("") and not same_clock("someone-else")
