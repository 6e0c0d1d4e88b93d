"""Every field of the three messages the network can send a homie process, at extreme values.

Against live processes: a robot gets command packets (tagged by the holder, so each field is
what decides) and lease requests; a driving cockpit gets forged state messages beside the
robot's real ones. Each field takes 0, the largest and smallest values of its type, NaN,
infinities, a huge string, and values of the wrong type. Nothing may crash, and every
refusal must be counted where the operator can see it: packets in the robot's reject
counters, lease requests in its `lease.malformed`, states in the cockpit's `bad_states`.
What each message should get is decided by the same parsers the processes run.
"""

from __future__ import annotations

import json
import math
import struct
import time

import msgpack
import pytest
import zenoh

from homie_common import qos
from homie_common.keys import RobotKeys, source_instance
from homie_common.lease import LeaseReply, LeaseRequest
from homie_common.packet import PACKET_SIZE, tag
from homie_common.state import RobotState
from tests.e2e.procs import cockpit
from tests.e2e.test_hardening_e2e import lease_op
from tests.timing import scaled

pytestmark = pytest.mark.e2e
SOURCE = 93
F32_MAX = 3.4028234663852886e38
# The documented layout (docs/protocol.md): the fields in order, with their struct codes.
LAYOUT = "<2sBBHHIQ4f14f14Hf"
FIELDS = [("flags", 2, "B"), ("source_id", 3, "H"), ("lease_epoch", 4, "H"), ("seq", 5, "I"), ("t_send_ns", 6, "Q"),
          *[(f"loco[{i}]", 7 + i, "f") for i in range(4)], ("arms[0]", 11, "f"), ("arms[13]", 24, "f"),
          ("hands[0]", 25, "H"), ("hands[13]", 38, "H"), ("waist_yaw", 39, "f")]
INT_MAX = {"B": 0xFF, "H": 0xFFFF, "I": 0xFFFFFFFF, "Q": 2**64 - 1}
FLOATS = [0.0, F32_MAX, -F32_MAX, math.nan, math.inf, -math.inf, 1e-45]
ODD = [0, 2**64 - 1, -(2**63), math.nan, math.inf, -math.inf, "x" * 100_000, "", [], {"a": 1}, None, True,
       b"\xff" * 16, [1.5] * 1000]


def packets(source: int, epoch: int, key: bytes, first_seq: int):
    """One tagged packet per field and extreme value, everything else a valid next packet."""
    seq = first_seq
    for name, index, code in FIELDS:
        for value in (FLOATS if code == "f" else [0, INT_MAX[code]]):
            body = [b"HM", 2, 0b11110, source, epoch, seq, time.time_ns(), 0.0, 0.0, 0.0, 0.74, *[0.0] * 14, *[0] * 14, 0.0]
            body[index] = value
            raw = struct.pack(LAYOUT, *body)
            seq += 1
            yield name, raw + tag(raw, key)


def test_command_packets_with_every_field_at_its_extremes(still_robot):
    proc, rec = still_robot
    keys = RobotKeys("g1a")
    token = rec.session.liveliness().declare_token(keys.alive("cockpit", source_instance(SOURCE)))
    lease = lease_op(rec.session, keys, "acquire", source=SOURCE)
    assert lease.ok
    pub = qos.QoS(qos.COMMAND.priority, zenoh.CongestionControl.BLOCK, True).publisher(rec.session, keys.cmd)
    sent = 0
    for _, data in packets(SOURCE, lease.epoch, lease.secret, 1):
        assert len(data) == PACKET_SIZE
        pub.put(data)
        sent += 1
        time.sleep(0.003)
    judged = rec.wait_for(lambda s: s.counters["accepted"] + sum(s.counters["rejected"].values()) >= sent, timeout=10)
    assert judged is not None, rec.latest().counters
    c = judged.counters
    assert c["accepted"] + sum(c["rejected"].values()) == sent and c["errors"] == 0, c
    assert c["accepted"] > 0 and c["rejected"]["nonfinite"] > 0 and c["rejected"]["not_owner"] > 0, c
    t0 = judged.loop["ticks"]
    time.sleep(scaled(0.5))
    assert proc.p.poll() is None and rec.latest().loop["ticks"] > t0  # the loop runs on
    assert all(abs(x) < 10 for x in rec.latest().q_target)  # clamped to the joint limits, never 3.4e38
    token.undeclare()


def lease_requests():
    """Requests with one field replaced, for each op, plus payloads that are no request at all."""
    for op in ("status", "acquire", "release", "transfer", "engage", "reset"):
        base = {"op": op, "source_id": SOURCE, "name": "fuzz", "to": SOURCE + 1, "secret": bytes(16), "seed": 3}
        for field in ("op", "source_id", "name", "to", "auto", "secret", "seed"):
            for value in ODD:
                yield msgpack.packb({**base, field: value}, use_bin_type=True)
    yield from (b"", b"\xc1", msgpack.packb([1, 2, 3]), msgpack.packb("acquire"), b"\x00" * (2 << 20))


def test_lease_requests_with_every_field_at_its_extremes(still_robot):
    proc, rec = still_robot
    keys = RobotKeys("g1a")
    malformed = answered = 0
    for payload in lease_requests():
        try:
            LeaseRequest.from_bytes(payload)
        except ValueError:
            malformed += 1
        replies = [r for r in rec.session.get(keys.lease, payload=payload, timeout=scaled(5.0)) if r.ok is not None]
        assert len(replies) == 1, payload[:80]
        LeaseReply.from_bytes(replies[0].ok.payload.to_bytes())  # a well-formed answer to each
        answered += 1
    assert answered > 500 and malformed > 0
    counted = rec.wait_for(lambda s: s.counters["lease"]["malformed"] >= malformed, timeout=5)
    assert counted is not None and counted.counters["lease"]["malformed"] == malformed, rec.latest().counters
    assert proc.p.poll() is None and counted.lease_holder is None  # nothing moved the lease


def forged_states(real: dict):
    """The robot's own state with one field (or one field inside a map) replaced."""
    nested = [(k, sub) for k in ("imu", "cmd", "lease", "counters", "latency", "loop") if isinstance(real.get(k), dict)
              for sub in list(real[k])[:4]]
    for key in [*real, "engage_error", "base_vel", "latency_samples_us", "joint_names"]:
        for value in ODD:
            yield msgpack.packb({**real, key: value}, use_bin_type=True)
    for key, sub in nested:
        for value in ODD:
            yield msgpack.packb({**real, key: {**real[key], sub: value}}, use_bin_type=True)
    yield from (b"", b"\xc1", msgpack.packb([1]), msgpack.packb({"v": 1}))


def test_a_driving_cockpit_takes_forged_states_of_every_shape(still_robot, tmp_path, port):
    _, rec = still_robot
    script = tmp_path / "still.txt"
    script.write_text("0.0 height=0.74\n12.0\n")
    stats = tmp_path / "cockpit.json"
    cp = cockpit(port, tmp_path / "cockpit.log", "--input", "script", str(script), "--source-id", "61",
                 "--rt-priority", "0", "--json", str(stats))
    try:
        driving = rec.wait_for(lambda s: s.lease_holder == 61, timeout=30.0)
        assert driving is not None, cp.output()
        real = msgpack.unpackb(driving.to_bytes(), raw=False)
        pub = rec.session.declare_publisher(RobotKeys("g1a").state, congestion_control=zenoh.CongestionControl.BLOCK)
        bad = sent = 0
        for payload in forged_states(real):
            try:
                RobotState.from_bytes(payload)
            except ValueError:
                bad += 1
            pub.put(payload)
            sent += 1
            time.sleep(0.004)
        assert sent > 300 and bad > 200
        assert cp.wait(timeout=scaled(60.0)) == 0, cp.output()
        assert "Traceback" not in cp.output(), cp.output()
        assert json.loads(stats.read_text())["bad_states"] == bad
    finally:
        cp.stop()
