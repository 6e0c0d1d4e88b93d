"""π_auto's temporal ensembling: what the sender gets between and across chunks."""

from __future__ import annotations

import numpy as np
import pytest

from homie_policy.auto.driver import ensemble


def ramp(t0: float, offset: float = 0.0) -> tuple[float, np.ndarray]:
    """A chunk of 10 steps at 10 Hz whose value is the step's time since t0 = 0 (a ramp), plus `offset`."""
    return t0, (t0 + np.arange(10) / 10.0)[:, None] + offset


def test_between_steps_the_action_is_interpolated_not_held():
    assert ensemble([ramp(0.0)], 0.25, 10, 0.1)[0] == pytest.approx(0.25)


def test_chunks_that_agree_give_the_same_action_and_ones_that_disagree_are_averaged_older_first():
    assert ensemble([ramp(0.0), ramp(0.1), ramp(0.2)], 0.35, 10, 0.1)[0] == pytest.approx(0.35)
    got = ensemble([ramp(0.0, offset=1.0), ramp(0.1)], 0.3, 10, 0.1)[0]
    w_old = np.exp(0.1) / (1 + np.exp(0.1))
    assert got == pytest.approx(0.3 + w_old) and got > 0.3 + 0.5  # the older chunk weighs more


def test_a_chunk_past_its_end_drops_out_but_the_newest_always_counts():
    old, new = ramp(0.0, offset=5.0), ramp(0.95)
    assert ensemble([old, new], 1.0, 10, 0.1)[0] == pytest.approx(1.0)  # the old one ended at 0.9 s
    assert ensemble([new], 3.0, 10, 0.1)[0] == pytest.approx(0.95 + 0.9)  # held at its last step
