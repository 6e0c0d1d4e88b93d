"""The shipped Zenoh link configurations work: robot and cockpit drive through each pair."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from tests.e2e.procs import Proc, StateRecorder, console_script

pytestmark = pytest.mark.e2e
DEPLOY = Path(__file__).parents[2] / "deploy" / "zenoh"


def localize(src: Path, dst: Path, port: int) -> Path:
    text = src.read_text().replace("robot.local", "127.0.0.1").replace("0.0.0.0", "127.0.0.1")
    dst.write_text(re.sub(r":7447", f":{port}", text))
    return dst


# What each pair must open to the robot: (protocol, priorities, reliable) per link.
EXPECTED_LINKS = {
    "prio-links": {("tcp", (0, 4), True), ("tcp", (5, 7), True)},
    "udp-commands": {("udp", (1, 1), False), ("tcp", (0, 7), True)},
}


@pytest.mark.parametrize("pair", ["prio-links", "udp-commands"])
def test_pair_carries_commands_and_state(pair, tmp_path, port):
    """Both links open (proven by the cockpit's own link list), and the stream drives; the
    UDP pair sends every packet twice, and the robot keeps one copy and counts the other."""
    robot_cfg = localize(DEPLOY / f"robot-{pair}.json5", tmp_path / "robot.json5", port)
    cockpit_cfg = localize(DEPLOY / f"cockpit-{pair}.json5", tmp_path / "cockpit.json5", port)
    robot = Proc([console_script("homie-robot"), "--sim", "--zenoh-config", str(robot_cfg)], tmp_path / "robot.log")
    rec = StateRecorder(port)
    try:
        rec.wait_ready(robot)
        script = tmp_path / "s.txt"
        script.write_text("0 left_arm=0,0,0,0,0,0,0\n2 left_arm=0,0,0,0.4,0,0,0\n3\n")
        stats = tmp_path / "stats.json"
        copies = 2 if pair == "udp-commands" else 1
        c = Proc([console_script("homie-cockpit"), "--zenoh-config", str(cockpit_cfg), "--input", "script", str(script),
                  "--json", str(stats), "--copies", str(copies)], tmp_path / "cockpit.log")
        assert c.wait(timeout=30) == 0, c.output()
        report = json.loads(stats.read_text())
        sent = report["sent"]
        final = rec.wait_for(lambda s: s.mode == "hold", timeout=2)
        # UDP is best effort: on a loaded machine a few packets (12 of 747 once) lose both copies
        assert final is not None and final.counters["accepted"] >= (0.95 if copies == 2 else 0.99) * sent
        to_robot = {(link["dst"].split("/")[0], tuple(link["priorities"]), link["reliable"])
                    for link in report["links"] if link["dst"].endswith(("rel=0", "rel=1")) or f":{port}" in link["dst"]}
        assert to_robot == EXPECTED_LINKS[pair], report["links"]
        repeats = final.counters["repeats"]
        if copies == 2:
            assert repeats >= 0.99 * sent and repeats == final.counters["rejected"]["stale_seq"]
        else:
            assert repeats == 0
    finally:
        rec.close()
        robot.stop()
