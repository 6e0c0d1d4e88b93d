"""A cockpit started before its robot waits for it, saying so, for as long as it takes: a
simulated robot on a busy machine took up to a minute to publish its first state."""

from __future__ import annotations

import time

import pytest

from tests.e2e.procs import cockpit, watched_robot

pytestmark = pytest.mark.e2e


def test_a_cockpit_waits_for_a_robot_that_starts_late(tmp_path, port):
    script = tmp_path / "s.txt"
    script.write_text("0 vx=0\n60\n")
    c = cockpit(port, tmp_path / "cockpit.log", "--input", "script", str(script), "--source-id", "515")
    try:
        time.sleep(12)  # longer than the 10 s a cockpit used to wait before giving up
        assert c.p.poll() is None, c.output()
        assert "waiting 10 s for robot 'g1a'" in c.output() and "Ctrl-C to stop" in c.output()
        with watched_robot(port, tmp_path / "robot.log") as (_robot, rec):
            driven = rec.wait_for(lambda s: s.mode == "teleop" and s.lease_holder == 515, timeout=30)
            assert driven is not None, c.output()
    finally:
        c.stop()
