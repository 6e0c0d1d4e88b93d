"""Two robots on one Zenoh network, two cockpits at once: each robot follows its own
operator only (two leases, two key prefixes, no cross-talk)."""

from __future__ import annotations

import numpy as np
import pytest

from homie_common.keys import RobotKeys
from homie_common.packet import CommandPacket, decode
from tests.conftest import free_port
from tests.e2e.procs import Proc, StateRecorder, console_script, robot

pytestmark = pytest.mark.e2e
ZERO = "0,0,0,0,0,0,0"
POSES = {"g1a": ("-0.6,0.3,0.2,0.9,0.3,0.2,-0.2", "-0.6,-0.3,-0.2,0.9,-0.3,0.2,0.2"),
         "g1b": ("-0.2,0.8,-0.3,1.3,-0.4,-0.3,0.3", "0.3,-0.5,0.4,0.6,0.5,-0.2,-0.3")}


def test_two_cockpits_drive_two_robots_each_its_own(tmp_path, port):
    port_b = free_port()
    ra = robot(port, tmp_path / "g1a.log", robot_id="g1a")
    rb = Proc([console_script("homie-robot"), "--sim", "--robot", "g1b", "--listen", f"tcp/127.0.0.1:{port_b}",
               "--connect", f"tcp/127.0.0.1:{port}"], tmp_path / "g1b.log")
    rec = {"g1a": StateRecorder(port, "g1a"), "g1b": StateRecorder(port, "g1b")}  # both seen from A's endpoint
    cockpits = []
    try:
        rec["g1a"].wait_ready(ra)
        rec["g1b"].wait_ready(rb)
        # Who sends on each robot's command key, as its own subscriber would hear it.
        senders: dict[str, set[int]] = {"g1a": set(), "g1b": set()}

        def hear(rid):
            def on(sample):
                p = decode(sample.payload.to_bytes())
                if isinstance(p, CommandPacket):
                    senders[rid].add(p.source_id)
            return on

        spies = [rec[rid].session.declare_subscriber(RobotKeys(rid).cmd, hear(rid)) for rid in senders]
        for rid, p in (("g1a", port), ("g1b", port_b)):
            left, right = POSES[rid]
            script = tmp_path / f"{rid}.txt"
            script.write_text(f"0 left_arm={ZERO} right_arm={ZERO}\n1.0 left_arm={left} right_arm={right}\n4.0\n")
            cockpits.append(Proc([console_script("homie-cockpit"), "--robot", rid, "--connect", f"tcp/127.0.0.1:{p}",
                                  "--source-id", "101" if rid == "g1a" else "202", "--input", "script", str(script)],
                                 tmp_path / f"cockpit-{rid}.log"))
        for c in cockpits:
            assert c.wait(timeout=40) == 0, c.output()
        for rid, source in (("g1a", 101), ("g1b", 202)):
            states = rec[rid].snapshot()
            names = rec[rid].joint_names
            arm = [names.index(n) for n in names if "shoulder" in n or "elbow" in n or "wrist" in n]
            target = np.array([float(x) for side in POSES[rid] for x in side.split(",")])
            driven = [s for s in states if s.lease_holder == source and s.mode == "teleop"]
            assert driven, f"{rid} was never driven by source {source}"
            assert np.abs(np.asarray(driven[-1].q)[arm] - target).max() < 0.05
            assert {s.lease_holder for s in states} <= {None, source}  # never the other operator
            # The other's packets never arrive here. (A not_owner or two can be the operator's own
            # last packets, overtaken by its release on the lease channel.)
            assert senders[rid] == {source}, senders
        for spy in spies:
            spy.undeclare()
    finally:
        for c in cockpits:
            c.stop()
        for r in rec.values():
            r.close()
        rb.stop()
        ra.stop()
