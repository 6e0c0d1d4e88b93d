"""The Wi-Fi tests' rig: robot and cockpit in two network namespaces joined by the link
emulator, with the shipped UDP-commands Zenoh configuration (SHM off, so traffic really
crosses the link), and a recorder beside the robot writing every state it publishes.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from tests import reaper
from tests.e2e.procs import console_script
from tests.timing import scaled

DEPLOY = Path(__file__).parents[2] / "deploy" / "zenoh"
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


class WifiRig:
    """Robot, recorder and a scripted cockpit over `link`; logs and the state file in `tmp`."""

    def __init__(self, link, tmp: Path) -> None:
        addr = link.names.robot_addr
        robot_cfg = config("robot-udp-commands.json5", tmp / "robot.json5", addr)
        cockpit_cfg = config("cockpit-udp-commands.json5", tmp / "cockpit.json5", addr)
        self.tmp = tmp
        self.states = StateLog(tmp / "states.jsonl")
        self._logs = {n: open(tmp / f"{n}.log", "wb") for n in ("robot", "dump", "cockpit")}
        out = {"stderr": subprocess.STDOUT, "start_new_session": True}
        self.procs = [reaper.track(link.run_in("robot", [
            console_script("homie-robot"), "--sim", "--zenoh-config", str(robot_cfg), "--engage-ramp", "0.3"],
            stdout=self._logs["robot"], **out))]
        dump_cfg = tmp / "dump.json5"  # the recorder sits beside the robot: no link in between
        dump_cfg.write_text('{ mode: "peer", scouting: { multicast: { enabled: false } } }')
        self.procs.append(reaper.track(link.run_in("robot", [
            sys.executable, str(Path(__file__).with_name("state_dump.py")), f"tcp/{addr}:{PORT}", "g1a",
            str(self.states.path), str(dump_cfg)], stdout=self._logs["dump"], **out)))
        script = tmp / "slow.txt"
        lines = [f"{t} left_arm={0.15 * np.sin(t / 3):.3f},0,0,0.3,0,0,0 right_arm=0,0,0,0.3,0,0,0" for t in range(0, 241)]
        script.write_text("\n".join(lines) + "\n")
        self.procs.append(reaper.track(link.run_in("cockpit", [
            console_script("homie-cockpit"), "--zenoh-config", str(cockpit_cfg), "--input", "script", str(script),
            "--lease-wait", "30"], stdout=self._logs["cockpit"], **out)))

    def log_tail(self, name: str, chars: int = 2000) -> str:
        return (self.tmp / f"{name}.log").read_text(errors="replace")[-chars:]

    def stop(self) -> None:
        reaper.stop(list(reversed(self.procs)))
        for f in self._logs.values():
            f.close()
