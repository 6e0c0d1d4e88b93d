"""The audit's packet spoofing, replayed against a real robot driven by a real cockpit.

Before authenticated packets, anyone who read one state message (it names the holder's
source id and lease epoch, and the last accepted seq) could send packets the robot took as
the holder's: a higher seq was accepted, one at seq + 2^31 - 1 locked the operator out for
about 2 s, and a spoofed ESTOP was blamed on the victim. Now the cockpit's packets carry a
tag keyed by its lease secret, and nothing without it is accepted, on any link.
"""

from __future__ import annotations

import os
import time

import pytest
import zenoh

from homie_common import qos
from homie_common.keys import RobotKeys
from homie_common.packet import ALL_VALID, CommandPacket, Flag, encode
from tests.e2e.procs import StateRecorder, cockpit, robot

pytestmark = pytest.mark.e2e
VICTIM = 61


def forged(state, seq: int, key: bytes | None, flags: int = int(ALL_VALID)) -> bytes:
    """A packet in the victim's name, from what its state message shows."""
    arms = (0.0, 0.0, 0.0, 1.2, 0.0, 0.0, 0.0) * 2  # elbows bent: visible if it were ever applied
    return encode(CommandPacket(flags, VICTIM, state.lease_epoch, seq, time.time_ns(), (0.0, 0.0, 0.0, 0.74), arms), key)


def test_nobody_but_the_holder_gets_a_packet_accepted(still_robot, tmp_path, port, g1):
    _, rec = still_robot
    script = tmp_path / "still.txt"
    script.write_text("0.0 height=0.74\n40.0\n")
    cp = None
    try:
        cp = cockpit(port, tmp_path / "cockpit.log", "--input", "script", str(script), "--source-id", str(VICTIM),
                     "--rt-priority", "0")
        driving = rec.wait_for(lambda s: s.lease_holder == VICTIM and s.mode == "teleop", timeout=30.0)
        assert driving is not None, cp.output()
        # BLOCK, so that every forgery reaches the robot and can be counted.
        pub = qos.QoS(qos.COMMAND.priority, zenoh.CongestionControl.BLOCK, True).publisher(rec.session, RobotKeys("g1a").cmd)
        seen = rec.latest()
        seq = seen.cmd.seq
        t_attack = time.time_ns()
        for k in range(1, 51):  # plain v1 packets in the victim's name, ahead of its seq
            pub.put(forged(seen, seq + k, None))
        pub.put(forged(seen, seq + 2**31 - 1, os.urandom(16)))  # the lock-out, with a guessed secret
        for k in range(20):  # a spoofed e-stop, both ways
            pub.put(forged(seen, seq + 100 + k, None, int(ALL_VALID | Flag.ESTOP)))
            pub.put(forged(seen, seq + 200 + k, os.urandom(16), int(ALL_VALID | Flag.ESTOP)))
        counted = rec.wait_for(lambda s: s.counters["rejected"]["unauthenticated"] >= 70
                               and s.counters["rejected"]["mac"] >= 21, timeout=10.0)
        assert counted is not None, rec.latest().counters
        assert counted.counters["rejected"]["unauthenticated"] == 70 and counted.counters["rejected"]["mac"] == 21
        # The victim was never locked out: its own packets go on being accepted, and nothing stopped.
        later = rec.wait_for(lambda s: s.counters["accepted"] >= counted.counters["accepted"] + 25, timeout=10.0)
        assert later is not None, "the holder's packets stopped being accepted after the forgeries"
        during = [s for t, s in rec.states if t >= t_attack]
        assert all(s.mode == "teleop" for s in during), sorted({(s.mode, s.reason) for s in during})
        elbows = g1.arm_idx[[3, 10]]
        moved = max(float(abs(s.q_target[elbows] - seen.q_target[elbows]).max()) for s in during)
        assert moved < 0.3, f"an elbow target moved {moved:.2f} rad toward the forged 1.2"
    finally:
        if cp is not None:
            cp.stop()


def test_plain_packets_only_where_the_robot_was_told_to_take_them(tmp_path, port, g1):
    """`--accept-unauthenticated` is the explicit way back to v1; without it the same packets are refused."""
    from tests.e2e.test_hardening_e2e import lease_op, packet

    for flag, accepted in ((), False), (("--accept-unauthenticated",), True):
        proc = robot(port, tmp_path / f"robot{len(flag)}.log", "--policy", "none", *flag)
        rec = StateRecorder(port)
        try:
            rec.wait_ready(proc)
            keys = RobotKeys("g1a")
            token = rec.session.liveliness().declare_token(keys.alive("cockpit", "91"))
            lease = lease_op(rec.session, keys, "acquire", source=91)
            assert lease.ok, lease.reason
            pub = qos.QoS(qos.COMMAND.priority, zenoh.CongestionControl.BLOCK, True).publisher(rec.session, keys.cmd)
            for seq in range(1, 21):
                pub.put(packet(g1, lease.epoch, seq, time.time_ns(), None, source=91))
            c = rec.wait_for(lambda s: s.counters["accepted"] + s.counters["rejected"]["unauthenticated"] >= 20,
                             timeout=10.0)
            assert c is not None, rec.latest().counters
            assert c.counters["accepted"] == (20 if accepted else 0), c.counters
            token.undeclare()
        finally:
            rec.close()
            proc.stop()


def test_forgeries_over_the_udp_link_are_refused_too(tmp_path, port, g1):
    """The audit: commands on the UDP link cannot ride TLS. The tag does not need TLS: over the
    shipped UDP pair, a cockpit drives and an impostor on the same UDP link gets nothing accepted."""
    from tests.e2e.procs import Proc, console_script
    from tests.e2e.test_deploy_configs import DEPLOY, localize

    robot_cfg = localize(DEPLOY / "robot-udp-commands.json5", tmp_path / "robot.json5", port)
    cockpit_cfg = localize(DEPLOY / "cockpit-udp-commands.json5", tmp_path / "cockpit.json5", port)
    proc = Proc([console_script("homie-robot"), "--sim", "--policy", "none", "--zenoh-config", str(robot_cfg)],
                tmp_path / "robot.log")
    rec = StateRecorder(port)
    script = tmp_path / "still.txt"
    script.write_text("0.0 height=0.74\n30.0\n")
    cp = impostor = None
    try:
        rec.wait_ready(proc)
        cp = Proc([console_script("homie-cockpit"), "--zenoh-config", str(cockpit_cfg), "--input", "script", str(script),
                   "--source-id", str(VICTIM), "--rt-priority", "0"], tmp_path / "cockpit.log")
        seen = rec.wait_for(lambda s: s.lease_holder == VICTIM and s.mode == "teleop", timeout=30.0)
        assert seen is not None, cp.output()
        impostor = StateRecorder(port, config_file=cockpit_cfg)  # its command packets take the UDP link
        # Best effort, as commands are (so the UDP link carries them), but never dropped at the sender.
        pub = qos.QoS(qos.COMMAND.priority, zenoh.CongestionControl.BLOCK, True,
                      zenoh.Reliability.BEST_EFFORT).publisher(impostor.session, RobotKeys("g1a").cmd)
        before = rec.latest().counters["rejected"]
        marker = 1_000_000_000  # the forgeries' send stamps: an echo of one would mean it was accepted
        for k in range(100):
            p = CommandPacket(int(ALL_VALID), VICTIM, seen.lease_epoch, seen.cmd.seq + 10 + k, marker + k,
                              (0.0, 0.0, 0.0, 0.74), (0.0, 0.0, 0.0, 1.2, 0.0, 0.0, 0.0) * 2)
            pub.put(encode(p, None if k % 2 else os.urandom(16)))
            time.sleep(0.002)
        time.sleep(1.0)
        after = rec.latest().counters["rejected"]
        refused = sum(after[r] - before[r] for r in ("unauthenticated", "mac", "not_owner"))
        assert refused >= 80, (before, after)  # they arrived (a datagram or two may be lost on the way)
        during = [s for s in rec.snapshot() if s.t_ns >= seen.t_ns]
        assert not any(s.cmd is not None and marker <= s.cmd.t_send_ns < marker + 100 for s in during)
        assert all(s.mode == "teleop" for s in during[-10:]), rec.latest().reason
    finally:
        for p in (cp,):
            if p is not None:
                p.stop()
        if impostor is not None:
            impostor.close()
        rec.close()
        proc.stop()
