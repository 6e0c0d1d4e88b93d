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
