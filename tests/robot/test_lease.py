"""The lease arbiter: one holder, epochs, liveliness."""

from homie_common.lease import LeaseReply, LeaseRequest
from homie_robot.lease import LeaseArbiter


def arbiter(*alive):
    a = LeaseArbiter()
    for s in alive:
        a.token_appeared(str(s))
    return a


def test_acquire_free_lease_bumps_epoch():
    a = arbiter(1)
    r = a.handle(LeaseRequest("acquire", 1, "op1"))
    assert r.ok and r.holder == 1 and r.epoch == 1 and r.holder_name == "op1"
    again = a.handle(LeaseRequest("acquire", 1, "op1", secret=r.secret))
    assert again.ok and again.epoch == 1  # no change, no bump


def test_second_source_refused_while_held():
    a = arbiter(1, 2)
    a.handle(LeaseRequest("acquire", 1, "op1"))
    r = a.handle(LeaseRequest("acquire", 2, "op2"))
    assert not r.ok and r.holder == 1 and "op1" in r.reason
    assert a.allows(1, 1) and not a.allows(2, 1)


def test_acquire_needs_liveliness_token():
    a = arbiter()
    r = a.handle(LeaseRequest("acquire", 1))
    assert not r.ok and r.holder is None and "liveliness" in r.reason


def test_release_only_by_holder():
    a = arbiter(1, 2)
    secret = a.handle(LeaseRequest("acquire", 1)).secret
    assert not a.handle(LeaseRequest("release", 2, secret=secret)).ok
    r = a.handle(LeaseRequest("release", 1, secret=secret))
    assert r.ok and r.holder is None and r.epoch == 2


def test_transfer_to_live_source():
    a = arbiter(1, 2)
    secret = a.handle(LeaseRequest("acquire", 1)).secret
    assert not a.handle(LeaseRequest("transfer", 1, to=3, secret=secret)).ok
    r = a.handle(LeaseRequest("transfer", 1, to=2, secret=secret))
    assert r.ok and r.holder == 2 and r.epoch == 2
    claimed = a.handle(LeaseRequest("acquire", 2))  # the new holder claims it and gets its own secret
    assert claimed.ok and claimed.secret not in (None, secret)
    assert not a.handle(LeaseRequest("release", 1, secret=secret)).ok


def test_naming_the_holders_id_is_not_enough_to_move_its_lease():
    """The audit's finding: anyone could release or transfer by sending the holder's source id."""
    a = arbiter(1, 2)
    secret = a.handle(LeaseRequest("acquire", 1)).secret
    assert len(secret) == 16
    for req in (LeaseRequest("release", 1), LeaseRequest("transfer", 1, to=2), LeaseRequest("acquire", 1),
                LeaseRequest("release", 1, secret=bytes(16)), LeaseRequest("transfer", 1, to=2, secret=bytes(16))):
        r = a.handle(req)
        assert not r.ok and r.secret is None, req
    assert a.holder == 1 and a.epoch == 1
    assert a.handle(LeaseRequest("release", 1, secret=secret)).ok


def test_another_token_with_the_holders_id_lapses_nothing():
    """The audit's finding: declaring and dropping alive/<any role>/<holder id> lapsed the lease."""
    a = LeaseArbiter()
    a.token_appeared("homie/g1a/alive/cockpit/1")
    assert a.handle(LeaseRequest("acquire", 1)).ok
    a.token_appeared("homie/g1a/alive/viewer/1")
    assert not a.token_gone("homie/g1a/alive/viewer/1")
    assert a.holder == 1 and a.epoch == 1
    assert a.token_gone("homie/g1a/alive/cockpit/1") and a.holder is None


def test_holder_token_gone_lapses_lease():
    a = arbiter(1, 2)
    a.handle(LeaseRequest("acquire", 1))
    assert not a.token_gone("2")
    assert a.holder == 1
    assert a.token_gone("1")
    assert a.holder is None and a.epoch == 2
    assert not a.allows(1, 1)


def test_status_and_wire_round_trip():
    a = arbiter(1)
    a.handle(LeaseRequest("acquire", 1, "op"))
    r = LeaseReply.from_bytes(a.handle(LeaseRequest("status", 9)).to_bytes())
    assert r == LeaseReply(True, 1, 1, None, "op")
    req = LeaseRequest.from_bytes(LeaseRequest("transfer", 1, "x", to=2).to_bytes())
    assert req == LeaseRequest("transfer", 1, "x", 2)


def test_malformed_requests_rejected_with_reason():
    import msgpack
    import pytest

    for data, match in [
        (b"\xc1", "msgpack"),
        (msgpack.packb([1, 2]), "map"),
        (msgpack.packb({"op": "steal", "source_id": 1}), "unknown lease op"),
        (msgpack.packb({"op": "acquire", "source_id": 70000}), "source_id"),
    ]:
        with pytest.raises(ValueError, match=match):
            LeaseRequest.from_bytes(data)


def test_epoch_wraps_at_16_bits():
    a = arbiter(1)
    a.epoch = 0xFFFF
    assert a.handle(LeaseRequest("acquire", 1)).epoch == 0


def test_operator_takes_over_from_autonomous_holder_but_not_the_reverse():
    a = arbiter(1, 2, 3)
    assert a.handle(LeaseRequest("acquire", 1, "policy", auto=True)).ok and a.holder_auto
    assert not a.handle(LeaseRequest("acquire", 3, "policy2", auto=True)).ok
    r = a.handle(LeaseRequest("acquire", 2, "operator"))
    assert r.ok and r.holder == 2 and r.epoch == 2 and a.counters.takeovers == 1 and not a.holder_auto
    assert not a.handle(LeaseRequest("acquire", 1, "policy", auto=True)).ok


def test_holder_marked_auto_by_its_packets_can_be_reclaimed():
    a = arbiter(1, 2)
    a.handle(LeaseRequest("acquire", 1))
    assert not a.handle(LeaseRequest("acquire", 2)).ok
    a.mark_auto(1)
    assert a.handle(LeaseRequest("acquire", 2)).ok


def test_silence_lapses_the_lease():
    a = arbiter(1)
    a.handle(LeaseRequest("acquire", 1), now_ns=1_000)
    s = 1_000_000_000
    assert not a.check_silence(1_000 + s, None, s)  # a fresh holder gets the full second
    assert not a.check_silence(3 * s, 2 * s + 500, s)  # recent valid command
    assert a.check_silence(3 * s + 501, 2 * s, s)
    assert a.holder is None and a.epoch == 2 and a.counters.lapsed == 1


def test_refusals_are_counted_and_changes_reported():
    changes = []
    a = LeaseArbiter(on_change=lambda arb, why: changes.append((arb.holder, arb.epoch, why)))
    a.token_appeared("1")
    a.token_appeared("2")
    secret = a.handle(LeaseRequest("acquire", 1, "op1")).secret
    a.handle(LeaseRequest("acquire", 2))
    a.handle(LeaseRequest("release", 2, secret=secret))
    a.handle(LeaseRequest("transfer", 1, to=2, secret=secret))
    a.token_gone("2")
    assert a.counters.refused == 2 and a.counters.transfers == 1 and a.counters.lapsed == 1
    assert [c[:2] for c in changes] == [(1, 1), (2, 2), (None, 3)]
    assert "acquired by 1" in changes[0][2] and "transferred to 2" in changes[1][2] and "liveliness" in changes[2][2]
