"""Malformed packets over Zenoh to a running robot, interleaved with a valid stream."""

from __future__ import annotations

import math
import time
from collections import Counter

import numpy as np
import pytest
import zenoh

from homie_common import qos
from homie_common.keys import RobotKeys, source_instance
from homie_common.lease import LeaseReply, LeaseRequest
from tests.e2e.procs import StateRecorder, robot
from tests.fuzz_packets import N_REASONS, PacketFactory

pytestmark = pytest.mark.e2e
N_MALFORMED = 5000
SOURCE = 77


def acquire(session, keys, source):
    for _ in range(50):
        for reply in session.get(keys.lease, payload=LeaseRequest("acquire", source, "fuzzer").to_bytes(), timeout=1.0):
            r = LeaseReply.from_bytes(reply.ok.payload.to_bytes())
            if r.ok:
                return r
        time.sleep(0.1)
    raise AssertionError("lease not granted")


def test_malformed_stream_rejected_by_reason_while_valid_stream_drives(tmp_path, port, g1):
    proc = robot(port, tmp_path / "robot.log")
    rec = StateRecorder(port)
    try:
        rec.wait_ready(proc)
        keys = RobotKeys("g1a")
        token = rec.session.liveliness().declare_token(keys.alive("cockpit", source_instance(SOURCE)))
        lease = acquire(rec.session, keys, SOURCE)
        # BLOCK, not the command preset's DROP: this test must deliver every packet it counts.
        fuzz_qos = qos.QoS(qos.COMMAND.priority, zenoh.CongestionControl.BLOCK, True)
        pub = fuzz_qos.publisher(rec.session, keys.cmd)
        f = PacketFactory(SOURCE, lease.epoch, lease.secret, seed=7)
        expected: Counter = Counter()
        valid = 0
        arms = np.zeros(14)
        t0 = time.monotonic()
        next_t = t0
        for data, reason in f.stream(N_MALFORMED, per_valid=2):
            if reason is None:
                # The valid stream moves both elbows slowly, so tracking is visible.
                t = time.monotonic() - t0
                arms = np.zeros(14)
                arms[[3, 10]] = 0.4 + 0.3 * math.sin(t)
                data = f.sent_valid[-1] = _with_arms(f, arms)
                valid += 1
                next_t += 0.004
                time.sleep(max(0.0, next_t - time.monotonic()))
            else:
                expected[reason.value] += 1
            pub.put(data)
        during = rec.latest()  # the valid stream just ended: still driving, never tripped
        assert during.mode == "teleop" and during.counters["watchdog_trips"] == 0, (during.mode, during.reason)
        err = np.abs(during.q[g1.arm_idx] - arms).max()
        assert err < 0.08, f"arm tracking error {err:.3f} rad"
        # The robot has counted everything sent (or, if some never arrive, the checks below say so).
        final = rec.wait_for(lambda s: s.counters["accepted"] + sum(s.counters["rejected"].values())
                             >= valid + N_MALFORMED, timeout=3.0) or rec.latest()
        c = final.counters
        assert sum(expected.values()) == N_MALFORMED and len(expected) == N_REASONS
        assert c["accepted"] <= valid  # not one malformed packet accepted
        assert c["accepted"] >= 0.99 * valid
        for reason, n in expected.items():
            assert 0.99 * n <= c["rejected"][reason] <= n, (reason, c["rejected"][reason], n)
        token.undeclare()
    finally:
        rec.close()
        proc.stop()


def _with_arms(f: PacketFactory, arms: np.ndarray) -> bytes:
    """Re-encode the factory's newest valid packet with these arm targets (same seq)."""
    from homie_common.packet import decode, encode

    p = decode(f.sent_valid[-1])
    p.arms = tuple(float(a) for a in arms)
    p.t_send_ns = time.time_ns()
    return encode(p, f.key)
