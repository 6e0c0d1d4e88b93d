"""Which episodes are interventions: the recorder's view of the lease, tick by tick."""

from __future__ import annotations

import pytest

from homie_policy.recorder.takeover import TakeoverWatch

POLICY, OPERATOR, OTHER = 901, 900, 5


def feed(watch, ticks):
    for now, holder, auto, mode in ticks:
        watch.follow(now, holder, auto, mode)


def test_an_intervention_is_claimed_once_and_names_how_long_the_policy_had_driven():
    w = TakeoverWatch()
    feed(w, [(0.0, POLICY, True, "engaging"), (1.0, POLICY, True, "auto"), (6.0, OPERATOR, False, "engaging")])
    assert w.claim(5.0) == (False, None)  # an episode that began before the takeover is not one
    intervention, clock = w.claim(7.0)
    assert intervention and clock == pytest.approx(6.0)  # the robot followed the policy from t = 1
    assert w.claim(20.0) == (False, None)  # the operator's next episode is its own


def test_an_intervention_cut_at_a_gap_stays_one_in_every_piece():
    w = TakeoverWatch()
    feed(w, [(1.0, POLICY, True, "auto"), (6.0, OPERATOR, False, "engaging"), (7.0, OPERATOR, False, "teleop")])
    assert w.claim(7.0) == (True, pytest.approx(6.0))
    assert w.claim(8.5, continues=True) == (True, pytest.approx(7.5))  # the piece after a camera gap
    assert w.claim(12.0) == (False, None)  # a new drive of the operator's own
    assert w.claim(13.0, continues=True) == (False, None)  # and what continues it
    w = TakeoverWatch()
    feed(w, [(1.0, OPERATOR, False, "teleop")])
    assert w.claim(2.0, continues=True) == (False, None)  # a cut drive that was never an intervention


def test_a_lapse_before_the_operator_drives_keeps_the_takeover():
    w = TakeoverWatch()
    feed(w, [(1.0, POLICY, True, "auto"), (6.0, OPERATOR, False, "engaging"), (7.0, None, False, "hold"),
             (8.0, OPERATOR, False, "engaging")])
    assert w.claim(9.0) == (True, pytest.approx(8.0))


def test_any_other_new_holder_starts_afresh():
    w = TakeoverWatch()
    feed(w, [(1.0, POLICY, True, "auto"), (6.0, OPERATOR, False, "teleop"), (7.0, OTHER, False, "teleop")])
    assert w.claim(8.0) == (False, None)
    w = TakeoverWatch()
    feed(w, [(1.0, OTHER, False, "teleop"), (2.0, OPERATOR, False, "teleop")])  # no policy was driving
    assert w.claim(3.0) == (False, None)


def test_without_seeing_the_policy_follow_it_is_an_intervention_without_a_clock():
    w = TakeoverWatch()
    feed(w, [(1.0, POLICY, True, "engaging"), (2.0, OPERATOR, False, "teleop")])  # the policy never got to drive
    assert w.claim(3.0) == (True, None)


def test_a_round_draws_its_takeover_per_seed_within_the_span_asked_for():
    import argparse

    from homie_policy.collect import seconds_range, takeover_after

    assert seconds_range("3-14") == (3.0, 14.0) and seconds_range("2-2") == (2.0, 2.0)
    for bad in ("14-3", "3", "a-b", "-1-2"):
        with pytest.raises(argparse.ArgumentTypeError, match="A-B"):
            seconds_range(bad)
    times = [takeover_after(seed, (3.0, 14.0)) for seed in range(2000, 2050)]
    assert all(3.0 <= t <= 14.0 for t in times) and len(set(times)) == 50
    assert takeover_after(2001, (3.0, 14.0)) == times[1]  # the same seed takes over at the same moment
