"""Findings of the network audit, replayed against real processes: none may stop or stall them.

Each test is one crafted input that stopped a process before the fix: a valid packet from
the holder whose send time is the largest u64 (the robot's receive loop died on an
OverflowError), a forged state message whose latency lacks its percentiles (the cockpit
died on a KeyError), and a `damp` carrying a 4 MiB name (echoed in every state after it).
"""

from __future__ import annotations

import time

import msgpack
import numpy as np
import pytest

from homie_common import qos
from homie_common.keys import RobotKeys, source_instance
from homie_common.lease import LeaseReply, LeaseRequest
from homie_common.packet import ALL_VALID, CommandPacket, encode
from homie_common.state import RobotState
from tests.e2e.procs import StateRecorder, cockpit, robot
from tests.timing import scaled

pytestmark = pytest.mark.e2e
SOURCE = 91


def lease_op(session, keys, op: str, source: int = SOURCE, name: str = "hardening") -> LeaseReply:
    """The robot's answer; asked again while there is none, or while the robot has not yet
    seen the liveliness token declared just before (it travels on its own, and can come second)."""
    answer = None
    for _ in range(50):
        for reply in session.get(keys.lease, payload=LeaseRequest(op, source, name).to_bytes(), timeout=scaled(1.0)):
            if reply.ok is not None:
                answer = LeaseReply.from_bytes(reply.ok.payload.to_bytes())
                if answer.reason != "no liveliness token for this source yet":
                    return answer
        time.sleep(0.1)
    if answer is not None:
        return answer
    raise AssertionError(f"no reply to lease {op}")


def packet(g1, epoch: int, seq: int, t_send_ns: int, key: bytes | None, source: int = SOURCE, flags: int = int(ALL_VALID)) -> bytes:
    pose = g1.default_pose
    return encode(CommandPacket(flags=flags, source_id=source, lease_epoch=epoch, seq=seq, t_send_ns=t_send_ns,
                                loco=(0.0, 0.0, 0.0, g1.loco.default_height), arms=tuple(float(a) for a in pose[g1.arm_idx]),
                                hands=g1.hands_to_wire(pose[g1.hand_idx])), key)


def test_a_packet_sent_at_the_end_of_time_does_not_stop_the_robot(tmp_path, port, g1):
    proc = robot(port, tmp_path / "robot.log", "--policy", "none")
    rec = StateRecorder(port)
    try:
        rec.wait_ready(proc)
        keys = RobotKeys("g1a")
        token = rec.session.liveliness().declare_token(keys.alive("cockpit", source_instance(SOURCE)))
        lease = lease_op(rec.session, keys, "acquire")
        assert lease.ok
        pub = qos.COMMAND.publisher(rec.session, keys.cmd)
        pub.put(packet(g1, lease.epoch, 1, 2**64 - 1, lease.secret))  # valid in every field the wire checks
        for seq in range(2, 40):
            pub.put(packet(g1, lease.epoch, seq, time.time_ns(), lease.secret))
            time.sleep(0.004)
        after = rec.wait_for(lambda s: s.counters.get("accepted", 0) >= 39, timeout=10.0)
        assert after is not None, "the robot stopped accepting packets after the far-future one"
        assert after.counters.get("errors", 0) == 0
        time.sleep(scaled(1.5))  # past the next once-a-second latency summary, which holds the far-future sample
        assert proc.p.poll() is None, proc.output()
        token.undeclare()
    finally:
        rec.close()
        proc.stop()


def test_a_forged_state_message_does_not_stop_the_cockpit(tmp_path, port):
    script = tmp_path / "still.txt"
    script.write_text("0.0 height=0.74\n4.0\n")
    proc = robot(port, tmp_path / "robot.log", "--policy", "none")
    rec = StateRecorder(port)
    stats = tmp_path / "cockpit.json"
    cp = None
    try:
        rec.wait_ready(proc)
        cp = cockpit(port, tmp_path / "cockpit.log", "--input", "script", str(script), "--rt-priority", "0",
                     "--json", str(stats))
        real = rec.wait_for(lambda s: s.lease_holder is not None, timeout=30.0)
        assert real is not None, cp.output()
        forged = msgpack.unpackb(real.to_bytes(), raw=False)
        forged["latency"] = {"n": 1}  # the shape that raised KeyError: 'p50_ns' in the status line
        pub = rec.session.declare_publisher(RobotKeys("g1a").state)
        for _ in range(100):
            pub.put(msgpack.packb(forged, use_bin_type=True))
            time.sleep(0.01)
        assert cp.wait(timeout=60.0) == 0, cp.output()
        assert "Traceback" not in cp.output(), cp.output()
        assert stats.is_file()
    finally:
        if cp is not None:
            cp.stop()
        rec.close()
        proc.stop()


def test_a_damp_with_a_huge_name_is_refused_and_the_state_stays_small(tmp_path, port):
    proc = robot(port, tmp_path / "robot.log", "--policy", "none")
    rec = StateRecorder(port)
    try:
        rec.wait_ready(proc)
        keys = RobotKeys("g1a")
        reply = lease_op(rec.session, keys, "damp", source=4242, name="x" * (4 << 20))
        assert not reply.ok and "bad request" in (reply.reason or "")
        unseen = lease_op(rec.session, keys, "damp", source=4242, name="a person")
        assert not unseen.ok and "liveliness token" in unseen.reason  # damp is open to whoever can be seen
        token = rec.session.liveliness().declare_token(keys.alive("viewer", source_instance(4242)))
        deadline = time.monotonic() + scaled(5.0)
        while not (ok := lease_op(rec.session, keys, "damp", source=4242, name="a person")).ok:
            assert time.monotonic() < deadline, ok.reason  # the robot has not seen the token yet
            time.sleep(0.05)
        token.undeclare()
        state = rec.wait_for(lambda s: s.mode == "damping", timeout=5.0)
        assert state is not None and len(state.to_bytes()) < 64 * 1024
    finally:
        rec.close()
        proc.stop()


def test_the_state_the_robot_sends_passes_the_receivers_checks(tmp_path, port):
    """The checks are not so strict that a real robot's state fails them."""
    proc = robot(port, tmp_path / "robot.log", "--policy", "none")
    rec = StateRecorder(port)
    try:
        s = rec.wait_ready(proc)
        assert RobotState.from_bytes(s.to_bytes()).mode == s.mode
    finally:
        rec.close()
        proc.stop()


def test_a_second_robot_with_the_same_id_refuses_to_start(tmp_path, port):
    first = robot(port, tmp_path / "first.log", "--policy", "none")
    rec = StateRecorder(port)
    try:
        rec.wait_ready(first)
        from tests.e2e.procs import Proc, console_script

        second = Proc([console_script("homie-robot"), "--sim", "--policy", "none", "--robot", "g1a",
                       "--listen", "tcp/127.0.0.1:0", "--connect", f"tcp/127.0.0.1:{port}"], tmp_path / "second.log")
        try:
            assert second.wait(timeout=60.0) == 2, second.output()
            assert "g1a is already running" in second.output()
        finally:
            second.stop()
        assert first.p.poll() is None  # the first one is untouched
    finally:
        rec.close()
        first.stop()


def test_a_token_with_the_holders_id_under_another_role_lapses_nothing(tmp_path, port):
    """The audit: declaring and undeclaring alive/<any role>/<holder id> lapsed the holder's lease."""
    script = tmp_path / "long.txt"
    script.write_text("0.0 height=0.74\n30.0\n")
    proc = robot(port, tmp_path / "robot.log", "--policy", "none")
    rec = StateRecorder(port)
    cp = None
    try:
        rec.wait_ready(proc)
        cp = cockpit(port, tmp_path / "cockpit.log", "--input", "script", str(script), "--source-id", "61",
                     "--rt-priority", "0")
        held = rec.wait_for(lambda s: s.lease_holder == 61, timeout=30.0)
        assert held is not None, cp.output()
        keys = RobotKeys("g1a")
        # Other roles, and the holder's own key from another session: Zenoh reports that key gone
        # only when its last token goes, so the holder's lease outlives the impostor's token.
        for role in ("viewer", "cockpit2", "policy", "cockpit"):
            token = rec.session.liveliness().declare_token(keys.alive(role, source_instance(61)))
            time.sleep(0.2)
            token.undeclare()
        time.sleep(scaled(0.5))
        after = rec.latest()
        assert after.lease_holder == 61 and after.lease_epoch == held.lease_epoch, (after.lease_holder, after.reason)
        # Nor does a lease request naming the holder's id: release and engage need its lease secret.
        for op in ("release", "engage"):
            assert not lease_op(rec.session, keys, op, source=61).ok
        assert rec.latest().lease_holder == 61
    finally:
        if cp is not None:
            cp.stop()
        rec.close()
        proc.stop()


def test_a_storm_of_damp_requests_is_rate_limited(tmp_path, port):
    proc = robot(port, tmp_path / "robot.log", "--policy", "none")
    rec = StateRecorder(port)
    try:
        rec.wait_ready(proc)
        keys = RobotKeys("g1a")
        token = rec.session.liveliness().declare_token(keys.alive("viewer", source_instance(4343)))
        time.sleep(scaled(0.5))
        payload = LeaseRequest("damp", 4343, "storm").to_bytes()
        # All 200 sent before any answer is read: a burst, whatever the machine's speed.
        pending = [rec.session.get(keys.lease, payload=payload, timeout=scaled(5.0)) for _ in range(200)]
        replies = [LeaseReply.from_bytes(r.ok.payload.to_bytes()) for handler in pending for r in handler if r.ok]
        assert len(replies) == 200
        refused = [r for r in replies if not r.ok]
        assert any(r.ok for r in replies) and refused
        assert all("damp requests a second" in r.reason for r in refused), {r.reason for r in refused}
        assert proc.p.poll() is None
        token.undeclare()
    finally:
        rec.close()
        proc.stop()


def test_a_policy_that_outputs_nan_holds_the_legs_in_the_real_service(tmp_path, port, g1):
    """The audit: a π_loco whose output is NaN reached MuJoCo's controls and the robot collapsed.
    Weights that make every action NaN: the service runs on, each bad step counted, legs held."""
    from tests.robot.test_loco_runner import him_arrays

    arrays = him_arrays()
    arrays["actor.2.bias"][:] = np.nan
    policy = tmp_path / "nan.npz"
    np.savez(policy, **arrays)
    proc = robot(port, tmp_path / "robot.log", "--policy", str(policy), "--harness")
    rec = StateRecorder(port)
    try:
        first = rec.wait_ready(proc)
        later = rec.wait_for(lambda s: s.loop["ticks"] >= first.loop["ticks"] + 50, timeout=20)
        assert later is not None and proc.p.poll() is None, proc.output()
        c = later.counters
        assert c["policy_bad_outputs"] >= 40, c  # every tick since the start
        assert np.isfinite(later.q_target).all() and np.isfinite(later.q).all()
        assert later.mode not in ("fallen", "damping"), (later.mode, later.reason)
    finally:
        rec.close()
        proc.stop()
