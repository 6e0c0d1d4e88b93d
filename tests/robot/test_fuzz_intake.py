"""100 000 malformed packets through the validator: none accepted, each under its reason."""

from collections import Counter

from homie_common.keys import source_instance
from homie_common.lease import LeaseRequest
from homie_robot.intake import CommandIntake
from homie_robot.lease import LeaseArbiter
from tests.fuzz_packets import N_REASONS, PacketFactory

N = 100_000


def test_hundred_thousand_malformed_packets_none_accepted(g1):
    lease = LeaseArbiter()
    lease.token_appeared(source_instance(9))
    reply = lease.handle(LeaseRequest("acquire", 9))
    assert reply.ok
    intake = CommandIntake(g1, lease)
    f = PacketFactory(9, lease.epoch, reply.secret, seed=1)
    expected: Counter = Counter()
    valid = 0
    for data, reason in f.stream(N):
        got = intake.offer(data)
        if reason is None:
            assert got is None, "a valid packet was rejected"
            valid += 1
            last_valid_seq = f.seq
        else:
            assert got == reason, (got, reason)
            expected[reason.value] += 1
    c = intake.counters
    assert c.accepted == valid
    assert sum(expected.values()) == N
    assert {k: v for k, v in c.rejected.items() if v} == dict(expected)
    assert len(expected) == N_REASONS  # every class occurred
    assert intake.latest.packet.seq == last_valid_seq  # still tracking the valid stream
