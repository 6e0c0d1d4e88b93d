"""Through a Zenoh router (`homie-router`): two robots connect to it and listen nowhere, and
every `homie-cockpit lease` subcommand, damp first, reaches the robot it names."""

from __future__ import annotations

import json
import os
import re
import subprocess
import time
from pathlib import Path

import pytest

from tests import reaper
from tests.conftest import free_port
from tests.e2e.procs import ARM_JOINTS, Proc, StateRecorder, console_script
from tests.timing import scaled, wait_until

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
                if set(found) == {"g1a", "g1b"} and found["g1a"].get("cameras"):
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


POSE = {"g1a": "left_arm=-0.6,0.3,0.2,0.9,0.3,0.2,-0.2", "g1b": "left_arm=-0.2,0.6,-0.3,1.2,-0.4,-0.3,0.3"}


def left_arm(rec: StateRecorder) -> list[float]:
    q = rec.latest().q
    return [float(q[rec.joint_names.index(n)]) for n in ARM_JOINTS["left"]]


def near(rec: StateRecorder, pose: str, tol: float = 0.05) -> bool:
    want = [float(x) for x in pose.split("=")[1].split(",")]
    return rec.joint_names is not None and max(abs(a - b) for a, b in zip(left_arm(rec), want)) < tol


def test_a_fleet_through_one_router_holds_when_it_dies_and_drives_again_after(tmp_path, port):
    """Two robots, two cockpits and a viewer, all clients of one router: each cockpit names
    only its robot and the router; each robot follows its own operator; the router killed,
    every robot holds; the router back, the operators drive again without a restart."""
    endpoint = f"tcp/127.0.0.1:{port}"

    def start_router() -> Proc:
        proc = Proc([console_script("homie-router"), "--listen", endpoint], tmp_path / f"router-{time.monotonic_ns()}.log")
        assert wait_until(lambda: port in listening_ports(proc.p.pid), 20), proc.output()  # clients need it up to start
        return proc

    router = start_router()
    client = ["--connect", endpoint, "--zenoh-mode", "client"]  # everyone through the router, nobody linked directly
    robots = {r: Proc([console_script("homie-robot"), "--sim", "--robot", r, "--policy", "none", *client],
                      tmp_path / f"{r}.log") for r in ("g1a", "g1b")}
    viewer = {r: StateRecorder(port, r, mode="client") for r in robots}  # the viewer: state of both, through the router
    cockpits = {}
    try:
        for r, proc in robots.items():
            viewer[r].wait_ready(proc)
        for r in robots:
            script = tmp_path / f"{r}.txt"
            script.write_text(f"0 {viewer[r].arm_pose()}\n2 {POSE[r]}\n300\n")
            cockpits[r] = Proc([console_script("homie-cockpit"), "--robot", r, *client, "--input", "script", str(script)],
                               tmp_path / f"cockpit-{r}.log")
        for r in robots:
            assert viewer[r].wait_for(lambda s: s.mode == "teleop", timeout=30), cockpits[r].output()
            assert wait_until(lambda r=r: near(viewer[r], POSE[r]), 20), (r, left_arm(viewer[r]))
        holders = {r: viewer[r].latest().lease_holder for r in robots}
        assert holders["g1a"] != holders["g1b"]  # each robot its own operator
        for r in robots:
            rejected = viewer[r].latest().counters.get("rejected", {})
            assert not rejected.get("not_owner"), (r, rejected)  # no packet of the other cockpit reached it
        router.p.kill()  # the router dies: every robot loses its operator
        router.p.wait(timeout=scaled(10))
        for r, proc in robots.items():
            assert wait_until(lambda r=r: held(tmp_path / f"{r}.log"), 15), proc.output()
        epochs = {r: viewer[r].latest().lease_epoch for r in robots}
        restarted_ns = time.time_ns()
        router = start_router()
        for r in robots:
            again = viewer[r].wait_for(lambda s: s.t_ns > restarted_ns and s.mode == "teleop", timeout=60)
            assert again, f"{r} never driven again:\n{cockpits[r].output()[-3000:]}\n{robots[r].output()[-3000:]}"
            assert again.lease_epoch > epochs[r]  # the lease lapsed in the silence; the operator took it again
            assert "mode engaging" in robots[r].output().rsplit("mode hold: no valid command", 1)[-1]  # the gate again
            assert near(viewer[r], POSE[r])
    finally:
        for c in cockpits.values():
            c.stop()
        for rec in viewer.values():
            rec.close()
        for proc in robots.values():
            proc.stop()
        router.stop()


def held(log: Path) -> bool:
    """The robot's log says it went to hold for want of commands after driving (its state
    cannot be seen while the router is down)."""
    after = log.read_text(errors="replace").rsplit("mode teleop:", 1)[-1]
    return "mode hold: no valid command" in after


def test_two_routers_bridge_two_networks(tmp_path, port):
    """A robot on router A's network, its cockpit on router B's, B connected to A: the
    cockpit finds the robot by name across the bridge and drives it."""
    a, b = f"tcp/127.0.0.1:{port}", f"tcp/127.0.0.1:{free_port()}"
    b_port = int(b.rsplit(":", 1)[1])
    router_a = Proc([console_script("homie-router"), "--listen", a], tmp_path / "router-a.log")
    router_b = Proc([console_script("homie-router"), "--listen", b, "--connect", a], tmp_path / "router-b.log")
    robot = None
    try:
        assert wait_until(lambda: port in listening_ports(router_a.p.pid), 20), router_a.output()
        assert wait_until(lambda: b_port in listening_ports(router_b.p.pid), 20), router_b.output()
        robot = Proc([console_script("homie-robot"), "--sim", "--policy", "none", "--connect", a, "--zenoh-mode", "client"],
                     tmp_path / "robot.log")
        seen = StateRecorder(b_port, mode="client")  # on B's side
        try:
            seen.wait_ready(robot)
            script = tmp_path / "s.txt"
            script.write_text(f"0 {seen.arm_pose()}\n2 {POSE['g1a']}\n5\n")
            c = Proc([console_script("homie-cockpit"), "--connect", b, "--zenoh-mode", "client", "--input", "script",
                      str(script)], tmp_path / "cockpit.log")
            assert c.wait(60) == 0, c.output()
            assert seen.wait_for(lambda s: s.counters.get("accepted", 0) > 500 and s.mode == "hold", timeout=10), \
                seen.latest()
            assert near(seen, POSE["g1a"])
        finally:
            seen.close()
    finally:
        if robot is not None:
            robot.stop()
        router_b.stop()
        router_a.stop()
