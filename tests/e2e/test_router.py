"""Through a Zenoh router (`homie-router`): two robots connect to it and listen nowhere, and
every `homie-cockpit lease` subcommand, damp first, reaches the robot it names."""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import pytest

from tests import reaper
from tests.e2e.procs import Proc, StateRecorder, console_script
from tests.timing import scaled

pytestmark = pytest.mark.e2e


def listening_ports(pid: int) -> set[int]:
    """TCP ports process `pid` listens on, from /proc (no `ss` needed)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    ports = set()
    for table in ("tcp", "tcp6"):
        for row in Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]:
            f = row.split()
            if f[3] == "0A" and f[9] in inodes:  # state LISTEN, one of this process's sockets
                ports.add(int(f[1].rsplit(":", 1)[1], 16))
    return ports


def lease(port: int, robot: str, *args: str) -> dict:
    r = subprocess.run([console_script("homie-cockpit"), "lease", *args, "--robot", robot, "--connect",
                        f"tcp/127.0.0.1:{port}"], capture_output=True, text=True, timeout=scaled(30),
                       stdin=subprocess.DEVNULL)
    assert "answered" not in r.stderr, r.stderr  # "no robot ... answered": the router lost the query
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_every_lease_subcommand_through_a_router(tmp_path, port):
    router = Proc([console_script("homie-router"), "--listen", f"tcp/127.0.0.1:{port}"], tmp_path / "router.log")
    endpoint = f"tcp/127.0.0.1:{port}"
    robots = {r: Proc([console_script("homie-robot"), "--sim", "--robot", r, "--policy", "none", "--connect", endpoint],
                      tmp_path / f"{r}.log") for r in ("g1a", "g1b")}
    recs = {r: StateRecorder(port, r) for r in robots}
    try:
        for r, proc in robots.items():
            recs[r].wait_ready(proc)
            assert listening_ports(proc.p.pid) == set(), f"{r} listens though it only named --connect"
        assert listening_ports(router.p.pid) == {port}
        # Found by name through the router: both robots, their modes, g1a's camera.
        video = Proc([console_script("homie-video"), "--robot", "g1a", "--source", "pattern", "--connect", endpoint],
                     tmp_path / "video.log")
        try:
            found = {}
            for _ in range(10):  # the camera's token arrives a moment after its process starts
                r = subprocess.run([console_script("homie-cockpit"), "robots", "--json", "--connect", endpoint],
                                   capture_output=True, text=True, timeout=scaled(30), stdin=subprocess.DEVNULL)
                assert r.returncode == 0, r.stderr
                found = json.loads(r.stdout)
                if found.get("g1a", {}).get("cameras"):
                    break
            assert set(found) == {"g1a", "g1b"}, found
            assert found["g1a"]["cameras"] == ["head"] and found["g1b"]["cameras"] == []
            assert all(f["mode"] in ("idle", "hold", "home") and f["lease_holder"] is None for f in found.values())
        finally:
            video.stop()
        # damp first: the e-stop must work through the router, from anyone seen
        assert lease(port, "g1a", "damp", "--source-id", "7")["ok"]
        assert recs["g1a"].wait_for(lambda s: s.mode == "damping", timeout=5)
        assert recs["g1b"].latest().mode != "damping"  # the other robot is untouched
        assert lease(port, "g1b", "status")["holder"] is None
        holder = reaper.spawn([console_script("homie-cockpit"), "lease", "acquire", "--robot", "g1a", "--source-id",
                               "31", "--connect", endpoint], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, stdin=subprocess.DEVNULL)
        line = holder.stdout.readline()
        secret = re.search(r"lease secret ([0-9a-f]{32})", line)
        assert secret, line
        proof = ["--source-id", "31", "--secret", secret.group(1)]
        assert lease(port, "g1a", "status")["holder"] == 31
        assert lease(port, "g1a", "engage", *proof)["ok"]  # out of damping
        assert recs["g1a"].wait_for(lambda s: s.mode != "damping", timeout=5)
        assert lease(port, "g1a", "standup", *proof)["ok"]  # the simulator's stand-up, the holder's
        answer = lease(port, "g1a", "reset", *proof)  # answered, and refused: g1a is no task scene
        assert not answer["ok"] and "task scenes" in answer["reason"]
        # transfer: to a cockpit (found through the router too) waiting in line for g1a
        script = tmp_path / "long.txt"
        script.write_text("0 vx=0\n60\n")
        waiting = Proc([console_script("homie-cockpit"), "--robot", "g1a", "--source-id", "32", "--wait-for-lease",
                        "--connect", endpoint, "--input", "script", str(script)], tmp_path / "waiting.log")
        try:
            assert recs["g1a"].wait_for(lambda s: s.lease_holder == 31, timeout=5)
            deadline = 10
            answer = lease(port, "g1a", "transfer", *proof, "--to", "32")
            while not answer["ok"] and "live" in (answer["reason"] or "") and deadline:  # its token still coming
                deadline -= 1
                answer = lease(port, "g1a", "transfer", *proof, "--to", "32")
            assert answer["ok"] and answer["holder"] == 32, answer
            assert recs["g1a"].wait_for(lambda s: s.mode == "teleop" and s.lease_holder == 32, timeout=15), waiting.output()
        finally:
            waiting.stop()
        holder.terminate()
        holder.wait(timeout=scaled(10))
        assert recs["g1a"].wait_for(lambda s: s.lease_holder is None, timeout=10)
        # release, by a holder of g1b this time
        holder = reaper.spawn([console_script("homie-cockpit"), "lease", "acquire", "--robot", "g1b", "--source-id",
                               "41", "--connect", endpoint], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, stdin=subprocess.DEVNULL)
        secret = re.search(r"lease secret ([0-9a-f]{32})", holder.stdout.readline())
        assert lease(port, "g1b", "release", "--source-id", "41", "--secret", secret.group(1))["ok"]
        assert lease(port, "g1b", "status")["holder"] is None
        holder.terminate()
        holder.wait(timeout=scaled(10))
    finally:
        for rec in recs.values():
            rec.close()
        for proc in robots.values():
            proc.stop()
        router.stop()
