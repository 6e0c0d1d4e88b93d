"""Packet validation at the robot: reasons counted, rejected packets never change a target."""

import numpy as np
import pytest

from homie_common.keys import source_instance
from homie_common.lease import LeaseRequest
from homie_common.packet import ALL_VALID, CommandPacket, Flag, encode, tag
from homie_robot.intake import CommandIntake, seq_newer
from homie_robot.lease import LeaseArbiter


def holder_intake(g1, source_id=11):
    lease = LeaseArbiter()
    lease.token_appeared(source_instance(source_id))
    assert lease.handle(LeaseRequest("acquire", source_id, "test")).ok
    return CommandIntake(g1, lease), lease


def pkt(lease, seq, source_id=11, epoch=1, plain=False, **kw):
    """A packet tagged with the lease's secret (v2), or a plain v1 one."""
    kw.setdefault("flags", int(ALL_VALID))
    kw.setdefault("loco", (0.0, 0.0, 0.0, 0.74))
    key = None if plain else lease.packet_key()
    return encode(CommandPacket(source_id=source_id, lease_epoch=epoch, seq=seq, t_send_ns=1, **kw), key)


@pytest.mark.parametrize(
    "seq, last, newer",
    [(1, 0, True), (0, 0, False), (0, 1, False), (0, 2**32 - 1, True), (5, 2**32 - 3, True),
     (2**32 - 3, 5, False), (2**31 - 1, 0, True), (2**31, 0, False)],
)
def test_seq_serial_arithmetic_wraps(seq, last, newer):
    assert seq_newer(seq, last) is newer


def test_accepts_in_order_and_rejects_duplicates_replays_reorders(g1):
    intake, lease = holder_intake(g1)
    assert intake.offer(pkt(lease, 10)) is None
    assert intake.offer(pkt(lease, 11)) is None
    assert intake.offer(pkt(lease, 11)) == "stale_seq"  # duplicate
    assert intake.offer(pkt(lease, 5)) == "stale_seq"  # replay / reorder
    assert intake.offer(pkt(lease, 13)) is None  # a gap (loss) is fine
    c = intake.counters
    assert c.accepted == 3 and c.rejected["stale_seq"] == 2


def test_identical_copy_is_a_repeat_but_an_altered_one_is_not(g1):
    """--copies 2 sends each packet twice: the copy is stale_seq (as docs/protocol.md says) and also
    counted as a repeat; a different packet reusing the seq is only stale_seq."""
    intake, lease = holder_intake(g1)
    first = pkt(lease, 20)
    assert intake.offer(first) is None
    assert intake.offer(first) == "stale_seq"
    assert intake.offer(pkt(lease, 20, arms=(0.1,) * 14)) == "stale_seq"  # same seq, other content
    assert intake.offer(pkt(lease, 19)) == "stale_seq"
    c = intake.counters
    assert c.accepted == 1 and c.rejected["stale_seq"] == 3 and c.repeats == 1
    assert intake.counters.as_dict()["repeats"] == 1


def test_seq_accepted_across_wraparound(g1):
    intake, lease = holder_intake(g1)
    for seq in (2**32 - 2, 2**32 - 1, 0, 1):
        assert intake.offer(pkt(lease, seq)) is None


def test_non_holder_and_wrong_epoch_rejected(g1):
    intake, lease = holder_intake(g1)
    assert intake.offer(pkt(lease, 1, source_id=99)) == "not_owner"
    assert intake.offer(pkt(lease, 2, epoch=lease.epoch + 1)) == "not_owner"
    assert intake.latest is None and intake.counters.rejected["not_owner"] == 2


def test_rejected_packet_never_changes_latest(g1):
    intake, lease = holder_intake(g1)
    assert intake.offer(pkt(lease, 1, arms=(0.2,) * 14)) is None
    before = intake.latest
    bad = bytearray(pkt(lease, 2, arms=(1.0,) * 14))
    bad[40] ^= 0xFF
    assert intake.offer(bytes(bad)) == "mac"
    assert intake.offer(pkt(lease, 3, arms=(1.0,) * 14, source_id=5)) == "not_owner"
    assert intake.offer(b"junk") == "length"
    assert intake.latest is before
    np.testing.assert_allclose(intake.latest.arms, 0.2, atol=1e-6)


def test_new_epoch_resets_sequence_window(g1):
    intake, lease = holder_intake(g1)
    assert intake.offer(pkt(lease, 1000)) is None
    assert lease.handle(LeaseRequest("release", 11, secret=lease._secret)).ok
    assert lease.handle(LeaseRequest("acquire", 11)).ok
    assert intake.offer(pkt(lease, 0, epoch=lease.epoch)) is None  # a restarted cockpit starts at 0


def test_out_of_range_values_are_clamped_and_counted(g1):
    intake, lease = holder_intake(g1)
    assert intake.offer(pkt(lease, 1, loco=(5.0, 0.0, 0.0, 2.0), arms=(10.0,) * 14)) is None
    cmd = intake.latest
    assert cmd.loco[0] == g1.loco.vx[1] and cmd.loco[3] == g1.loco.height[1]
    np.testing.assert_allclose(cmd.arms, g1.upper[g1.arm_idx])
    assert intake.counters.clamped == 1
    assert intake.offer(pkt(lease, 2)) is None
    assert intake.counters.clamped == 1


def test_out_of_range_in_an_invalid_group_is_not_counted(g1):
    intake, lease = holder_intake(g1)
    flags = int(Flag.LOCO_VALID)
    assert intake.offer(pkt(lease, 1, flags=flags, arms=(10.0,) * 14)) is None
    assert intake.counters.clamped == 0


def test_hands_decoded_over_joint_range(g1):
    intake, lease = holder_intake(g1)
    assert intake.offer(pkt(lease, 1, hands=(0,) * 7 + (65535,) * 7)) is None
    h = intake.latest.hands
    np.testing.assert_allclose(h[:7], g1.lower[g1.hand_idx][:7])
    np.testing.assert_allclose(h[7:], g1.upper[g1.hand_idx][7:])


def test_plain_v1_packets_are_refused_unless_the_robot_accepts_them(g1):
    intake, lease = holder_intake(g1)
    assert intake.offer(pkt(lease, 1, plain=True)) == "unauthenticated"
    assert intake.latest is None
    plain = CommandIntake(g1, lease, accept_plain=True)
    assert plain.offer(pkt(lease, 1, plain=True)) is None
    assert plain.offer(pkt(lease, 2)) is None  # a robot that accepts v1 still takes v2


def test_a_packet_tagged_with_another_secret_is_refused_and_moves_nothing(g1):
    """The audit's lock-out: a forged packet at seq + 2^31 - 1 must not move the sequence window."""
    intake, lease = holder_intake(g1)
    assert intake.offer(pkt(lease, 10)) is None
    good = pkt(lease, 11)
    forged = good[:8] + (10 + 2**31 - 1).to_bytes(4, "little") + good[12:124]
    forged += tag(forged, bytes(16))
    assert intake.offer(forged) == "mac"
    assert intake.offer(good) is None  # the holder's next packet still goes through
    assert intake.counters.rejected["mac"] == 1 and intake.counters.accepted == 2


def test_a_transferred_lease_takes_no_packet_until_its_holder_acquires(g1):
    """A transfer hands over the lease without a secret: packets wait for the new holder's acquire."""
    intake, lease = holder_intake(g1)
    lease.token_appeared(source_instance(12))
    assert lease.handle(LeaseRequest("transfer", 11, to=12, secret=lease.packet_key())).ok
    assert lease.packet_key() is None
    p = encode(CommandPacket(int(ALL_VALID), 12, lease.epoch, 1, 1, (0.0, 0.0, 0.0, 0.74)), bytes(16))
    assert intake.offer(p) == "mac"
    reply = lease.handle(LeaseRequest("acquire", 12))
    assert reply.ok and reply.secret == lease.packet_key()
    p = encode(CommandPacket(int(ALL_VALID), 12, lease.epoch, 2, 1, (0.0, 0.0, 0.0, 0.74)), reply.secret)
    assert intake.offer(p) is None


class FlakyChannel:
    """A subscriber channel whose iteration fails twice before it delivers its packets."""

    def __init__(self, payloads):
        self.payloads, self.failures = list(payloads), 2

    def __iter__(self):
        if self.failures:
            self.failures -= 1
            raise RuntimeError("the channel broke")
        for p in self.payloads:
            yield type("Sample", (), {"payload": type("P", (), {"to_bytes": lambda self, p=p: p})()})()


def test_a_receive_loop_that_fails_is_restarted_and_counted(g1, caplog):
    import threading

    from homie_robot.service import receive_commands

    intake, lease = holder_intake(g1)
    receive_commands(FlakyChannel([pkt(lease, 1), b"junk", pkt(lease, 2)]), intake, threading.Event())
    c = intake.counters
    assert c.rx_restarts == 2 and c.accepted == 2 and c.rejected["length"] == 1
    assert "the command receive loop failed (restart 2)" in caplog.text


def test_next_after_takes_packets_in_turn_while_young_and_skips_a_stale_burst(g1):
    intake, lease = holder_intake(g1)
    for seq in (1, 2, 3, 4):
        assert intake.offer(pkt(lease, seq)) is None
    a, b, c, d = intake.recent
    for i, cmd in enumerate((a, b, c, d)):
        cmd.mono_ns = 1_000_000 * i  # accepted 1 ms apart
    anyone = lambda cmd: True
    now = 3_000_000  # d just now, a 3 ms old
    assert intake.next_after(None, now, 5_000_000, anyone) is a  # all young: the oldest first
    assert intake.next_after(a, now, 5_000_000, anyone) is b
    assert intake.next_after(d, now, 5_000_000, anyone) is None  # the newest applied: nothing to do
    assert intake.next_after(a, now, 1_500_000, anyone) is c  # b is 2 ms old: overtaken
    assert intake.next_after(a, now, 0, anyone) is d  # 0: only ever the newest
    assert intake.next_after(a, now, 5_000_000, lambda cmd: cmd.packet.seq != 2) is c  # not usable: skipped
    assert intake.next_after(a, now, 5_000_000, lambda cmd: False) is None
