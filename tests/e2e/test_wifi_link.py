"""Control over the emulated Wi-Fi link: no trip at 3 ± 2 ms / 1 % loss; every cut holds.

Robot and cockpit run in two network namespaces joined by the link emulator, with the
shipped UDP-commands Zenoh configuration (SHM off, so traffic really crosses the link).
How soon a cut holds (150 ms worst of 50 here, on the robot's clock) is bench/bench_linkemu.py's.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.e2e.procs import console_script
from tests import reaper
from tests.timing import scaled

pytestmark = pytest.mark.e2e
DEPLOY = Path(__file__).parents[2] / "deploy" / "zenoh"
TRIALS = 50
CUT_S = 0.4  # each short cut: 4 watchdog periods, well inside the 1 s leases
PORT = 7447


def config(src: str, dst: Path, robot_addr: str) -> Path:
    text = (DEPLOY / src).read_text().replace("robot.local", robot_addr)
    text = text.replace("0.0.0.0", robot_addr)
    # SHM off: both namespaces share /dev/shm, large payloads would skip the link.
    text = text.replace("transport: {", "transport: {\n    shared_memory: { enabled: false },", 1)
    dst.write_text(text)
    return dst


class StateLog:
    """Reads the recorder's JSON lines incrementally (the file grows to thousands of states)."""

    def __init__(self, path: Path) -> None:
        self.path, self.states, self._offset, self._partial = path, [], 0, ""

    def read(self) -> list[dict]:
        if self.path.exists():
            with open(self.path) as f:
                f.seek(self._offset)
                chunk = f.read()
                self._offset = f.tell()
            lines = (self._partial + chunk).split("\n")
            self._partial = lines.pop()  # a half-written last line waits for the next read
            self.states += [json.loads(x) for x in lines if x]
        return self.states


def wait_mode(log: StateLog, mode: str, after_ns: int, timeout: float) -> dict | None:
    """The first state in `mode` stamped at or after `after_ns`."""
    end = time.monotonic() + scaled(timeout)
    while time.monotonic() < end:
        states = log.read()
        i = len(states)
        while i > 0 and states[i - 1]["t_ns"] >= after_ns:
            i -= 1
        hit = next((s for s in states[i:] if s["mode"] == mode), None)
        if hit is not None:
            return hit
        time.sleep(0.02)
    return None


def recent(log: StateLog, after_ns: int) -> str:
    """The robot's mode changes since `after_ns`, for a failure message."""
    changes, last = [], None
    for s in log.read():
        if s["t_ns"] >= after_ns and s["mode"] != last:
            last = s["mode"]
            lease = s["counters"].get("lease", {})
            changes.append(f"+{(s['t_ns'] - after_ns) / 1e6:.0f} ms {last} ({s.get('reason', '')}; lease {lease})")
    return "modes: " + ("; ".join(changes[-8:]) or "no state since")


def test_wifi_good_no_trip_then_every_cut_holds(make_link, tmp_path, g1):
    link = make_link("wifi-good", seed=3)
    addr = link.names.robot_addr
    robot_cfg = config("robot-udp-commands.json5", tmp_path / "robot.json5", addr)
    cockpit_cfg = config("cockpit-udp-commands.json5", tmp_path / "cockpit.json5", addr)
    dump = tmp_path / "states.jsonl"
    states_log = StateLog(dump)
    logs = {n: open(tmp_path / f"{n}.log", "wb") for n in ("robot", "dump", "cockpit")}
    robot = reaper.track(link.run_in("robot", [console_script("homie-robot"), "--sim", "--zenoh-config", str(robot_cfg),
                                               "--engage-ramp", "0.3"], stdout=logs["robot"], stderr=subprocess.STDOUT,
                                     start_new_session=True))
    dump_cfg = tmp_path / "dump.json5"  # the recorder sits beside the robot: no link in between
    dump_cfg.write_text('{ mode: "peer", scouting: { multicast: { enabled: false } } }')
    rec = reaper.track(link.run_in("robot", [sys.executable, str(Path(__file__).with_name("state_dump.py")),
                                             f"tcp/{addr}:{PORT}", "g1a", str(dump), str(dump_cfg)],
                                   stdout=logs["dump"], stderr=subprocess.STDOUT, start_new_session=True))
    script = tmp_path / "slow.txt"
    lines = [f"{t} left_arm={0.15 * np.sin(t / 3):.3f},0,0,0.3,0,0,0 right_arm=0,0,0,0.3,0,0,0" for t in range(0, 241)]
    script.write_text("\n".join(lines) + "\n")
    cockpit = reaper.track(link.run_in("cockpit", [console_script("homie-cockpit"), "--zenoh-config", str(cockpit_cfg),
                                                   "--input", "script", str(script), "--lease-wait", "30"],
                                       stdout=logs["cockpit"], stderr=subprocess.STDOUT, start_new_session=True))
    try:
        start = time.time_ns()
        assert wait_mode(states_log, "teleop", 0, timeout=60), (tmp_path / "robot.log").read_text()
        time.sleep(5.0)  # phase 1: the wifi-good link, no cut (a duration, not a wait: not scaled)
        s = states_log.read()
        steady = [x for x in s if x["t_ns"] > start]
        assert steady[-1]["mode"] == "teleop"
        assert steady[-1]["counters"]["watchdog_trips"] == 0, "watchdog tripped on wifi-good"
        trips_before = steady[-1]["counters"]["watchdog_trips"]

        hold_ms = []
        for trial in range(TRIALS):
            # A cut of a fixed length, shorter than the lease silence and the transport lease
            # (1 s each): healed on time whether or not this process has read the hold yet, so
            # a late read on a loaded machine cannot stretch it into a lapse.
            t_cut = time.time_ns()
            link.cut(True)
            time.sleep(CUT_S)
            link.cut(False)
            t_heal = time.time_ns()
            cut_ms = (t_heal - t_cut) / 1e6
            held = wait_mode(states_log, "hold", t_cut, timeout=2.0)
            assert held is not None and held["t_ns"] <= t_heal, \
                f"trial {trial}: no hold during the {cut_ms:.0f} ms cut; {recent(states_log, t_cut)}"
            # From the last valid command the robot accepted to the state saying hold.
            hold_ms.append((held["t_ns"] - held["cmd"]["t_recv_ns"]) / 1e6)
            assert wait_mode(states_log, "teleop", t_heal, timeout=5.0), \
                f"trial {trial}: no re-engage after a {cut_ms:.0f} ms cut; {recent(states_log, t_cut)}"
        hold_states = states_log.read()
        # A gap longer than the lease silence (1 s): the lease lapses, the cockpit takes it back
        # when the link returns, and the robot engages again through the gate.
        link.cut(True)
        time.sleep(1.6)
        link.cut(False)
        t_heal = time.time_ns()
        back = wait_mode(states_log, "teleop", t_heal, timeout=8.0)
        assert back is not None, (tmp_path / "cockpit.log").read_text()[-2000:]
        assert back["counters"]["lease"]["lapsed"] >= 1
        states = hold_states
    finally:
        reaper.stop([cockpit, rec, robot])
        for f in logs.values():
            f.close()

    # Each cut held, after the last command the robot took (the figure, not a bound: a busy machine stretches it).
    print(f"link cut -> hold: median {np.median(hold_ms):.1f} ms, worst of {TRIALS} {max(hold_ms):.1f} ms")
    assert len(hold_ms) == TRIALS and min(hold_ms) > 0, hold_ms
    # Each heal went through the gate (hold -> engaging -> teleop) and the arm targets did not move while held.
    modes = [x["mode"] for x in states]
    arm = g1.arm_idx
    for i in range(1, len(states)):
        if modes[i - 1] == "hold" and modes[i] not in ("hold", "home"):
            assert modes[i] in ("engaging", "engage_blocked"), f"left hold straight to {modes[i]}"
        if modes[i - 1] == "hold" and modes[i] == "hold":
            moved = np.abs(np.array(states[i]["q_target"])[arm] - np.array(states[i - 1]["q_target"])[arm]).max()
            assert moved < 1e-6, "arm targets moved while in hold"
    final_trips = states[-1]["counters"]["watchdog_trips"]
    assert final_trips - trips_before >= TRIALS  # every cut tripped it, as it must
