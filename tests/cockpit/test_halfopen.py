"""When the cockpit decides its link to the robot is half-open and moves to a new session
(homie_drive/halfopen.py): only on signs a plain long gap does not give, and not too often."""

from __future__ import annotations

from homie_common.lease import NO_TOKEN, LeaseReply
from homie_drive.halfopen import HalfOpenWatch


def refused(reason: str) -> LeaseReply:
    return LeaseReply(False, None, 4, reason)


def test_a_robot_that_answers_without_seeing_our_token_is_a_sign():
    w = HalfOpenWatch()
    assert "no liveliness token" in w.after_refusal(refused(NO_TOKEN), 10.0)


def test_no_answer_or_another_refusal_is_not():
    w = HalfOpenWatch()
    assert w.after_refusal(None, 10.0) is None  # the link is simply down
    assert w.after_refusal(refused("held by operator (7)"), 10.0) is None


def test_a_lapse_soon_after_a_retake_is_a_sign_and_a_lapse_long_after_is_not():
    w = HalfOpenWatch(relapse_s=2.5)
    assert w.after_lapse(5.0) is None  # never retaken: a first lapse, after a gap
    w.retaken(10.0)
    assert w.after_lapse(20.0) is None  # drove ten seconds, then a gap
    w.retaken(30.0)
    assert "lapsed again 1.0 s after" in w.after_lapse(31.0)


def test_a_silent_robot_is_asked_at_most_every_probe_period_and_only_once_states_came():
    w = HalfOpenWatch(deaf_s=3.0, probe_every_s=1.0)
    assert not w.deaf(None, 100.0)  # no state yet: starting up, not deaf
    assert not w.deaf(10.0, 12.0)  # 2 s: within deaf_s
    assert w.deaf(10.0, 13.5)
    assert not w.deaf(10.0, 14.0)  # asked 0.5 s ago
    assert w.deaf(10.0, 14.6)


def test_silence_is_a_sign_only_while_the_robot_answers():
    w = HalfOpenWatch()
    assert w.after_silence(False, 4.0, 10.0) is None  # nothing answers: the link is down
    assert "no robot state for 4.0 s" in w.after_silence(True, 4.0, 10.0)


def test_at_most_one_move_per_period():
    w = HalfOpenWatch(every_s=5.0)
    assert w.after_refusal(refused(NO_TOKEN), 10.0) is not None
    assert w.after_refusal(refused(NO_TOKEN), 12.0) is None
    assert not w.deaf(0.0, 12.0)  # just moved: the new session gets its time
    assert w.after_refusal(refused(NO_TOKEN), 15.5) is not None
