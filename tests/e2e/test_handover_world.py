"""`homie-robot --sim --scene handover`: two robots in one world, two cockpits, each robot
following only its own operator, both publishing the same shared world."""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
import zenoh

from homie_common.keys import RobotKeys
from homie_common.scene import HANDOVER, build_spec, get_scene
from homie_common.session import ZenohOptions, open_session
from homie_common.state import unpack_sim_state
from homie_robot.backends.shared_world import SharedWorld
from homie_robot.rehearse import held_by
from tests.e2e.procs import Proc, StateRecorder, console_script

pytestmark = pytest.mark.e2e
ZERO = "0,0,0,0,0,0,0"
# g1a's right arm stays clear of the pedestal at its right hand, all the way there
POSES = {"g1a": ("-0.6,0.3,0.2,0.9,0.3,0.2,-0.2", "-0.9,-0.1,-0.2,0.6,-0.3,0.2,0.2"),
         "g1b": ("-0.2,0.8,-0.3,1.3,-0.4,-0.3,0.3", "0.3,-0.5,0.4,0.6,0.5,-0.2,-0.3")}
SOURCES = {"g1a": 101, "g1b": 202}
SCRIPTS = Path(__file__).resolve().parents[2] / "examples" / "scripts"


class SimStates:
    """The newest sim state each robot published."""

    def __init__(self, port: int, robots: list[str]) -> None:
        self.session = open_session(ZenohOptions(connect=[f"tcp/127.0.0.1:{port}"]))
        self.latest: dict[str, tuple] = {}
        self._lock = threading.Lock()
        self._subs = [self.session.declare_subscriber(RobotKeys(r).sim_state, self._on(r)) for r in robots]

    def _on(self, robot: str):
        def cb(sample: zenoh.Sample) -> None:
            with self._lock:
                self.latest[robot] = unpack_sim_state(sample.payload.to_bytes())
        return cb

    def get(self, robot: str) -> tuple:
        with self._lock:
            return self.latest[robot]

    def close(self) -> None:
        self.session.close()


def test_two_operators_drive_two_robots_in_one_world(tmp_path, port, g1):
    world_model = build_spec(g1, get_scene("handover"), ["g1a", "g1b"]).compile()
    proc = Proc([console_script("homie-robot"), "--sim", "--scene", "handover", "--listen", f"tcp/127.0.0.1:{port}"],
                tmp_path / "robots.log")
    rec = {r: StateRecorder(port, r) for r in POSES}
    sims = SimStates(port, list(POSES))
    cockpits = []
    try:
        for r in rec.values():
            r.wait_ready(proc)
        for rid in POSES:
            left, right = POSES[rid]
            script = tmp_path / f"{rid}.txt"
            script.write_text(f"0 left_arm={ZERO} right_arm={ZERO}\n1.0 left_arm={left} right_arm={right}\n4.0\n")
            cockpits.append(Proc([console_script("homie-cockpit"), "--robot", rid, "--connect", f"tcp/127.0.0.1:{port}",
                                  "--source-id", str(SOURCES[rid]), "--input", "script", str(script)],
                                 tmp_path / f"cockpit-{rid}.log"))
        for c in cockpits:
            assert c.wait(timeout=40) == 0, c.output()
        snaps = {rid: rec[rid].snapshot() for rid in POSES}
        names = rec["g1a"].joint_names
        arm = [names.index(n) for n in names if "shoulder" in n or "elbow" in n or "wrist" in n]
        for rid, source in SOURCES.items():
            target = np.array([float(x) for side in POSES[rid] for x in side.split(",")])
            driven = [s for s in snaps[rid] if s.lease_holder == source and s.mode == "teleop"]
            assert driven, f"{rid} was never driven by source {source}:\n{proc.output()}"
            assert np.abs(np.asarray(driven[-1].q)[arm] - target).max() < 0.05
            assert {s.lease_holder for s in snaps[rid]} <= {None, source}  # never the other operator
        # Both publish one and the same world, and each robot's joints in it are the ones it reports.
        worlds = {rid: sims.get(rid)[3] for rid in POSES}
        assert worlds["g1a"] == worlds["g1b"] and worlds["g1a"].scene == "handover"
        assert worlds["g1a"].robots == ("g1a", "g1b")
        for rid in POSES:
            qpos = sims.get(rid)[2]
            assert qpos.shape == (world_model.nq,)
            for other in POSES:
                adr = [world_model.jnt_qposadr[world_model.joint(f"{other}/{names[i]}").id] for i in arm]
                target = np.array([float(x) for side in POSES[other] for x in side.split(",")])
                assert np.abs(qpos[adr] - target).max() < 0.05, (rid, other)
        took = proc.terminate_and_time(signal.SIGTERM)
    finally:
        for c in cockpits:
            c.stop()
        for r in rec.values():
            r.close()
        sims.close()
        proc.stop()
    assert proc.p.returncode == 0 and took < 2.0, proc.output()


def test_two_scripted_operators_hand_the_apple_over(tmp_path, port, g1):
    """handover_a.txt on g1a's cockpit, handover_b.txt on g1b's, through Zenoh into one world."""
    proc = Proc([console_script("homie-robot"), "--sim", "--scene", "handover", "--listen", f"tcp/127.0.0.1:{port}"],
                tmp_path / "robots.log")
    rec = {r: StateRecorder(port, r) for r in SOURCES}
    sims = SimStates(port, list(SOURCES))
    cockpits = []
    try:
        for r in rec.values():
            r.wait_ready(proc)
        for rid, source in SOURCES.items():
            cockpits.append(Proc([console_script("homie-cockpit"), "--robot", rid, "--connect", f"tcp/127.0.0.1:{port}",
                                  "--source-id", str(source), "--input", "script", str(SCRIPTS / f"handover_{rid[-1]}.txt")],
                                 tmp_path / f"cockpit-{rid}.log"))
        for c in cockpits:
            assert c.wait(timeout=60) == 0, c.output()
        time.sleep(1.5)  # the robots hold the scripts' last targets: the apple must stay put
        qpos = sims.get("g1b")[2]
    finally:
        for c in cockpits:
            c.stop()
        for r in rec.values():
            r.close()
        sims.close()
        proc.stop()
    world = SharedWorld(g1, HANDOVER, list(SOURCES))
    world.data.qpos[:] = qpos
    mujoco.mj_forward(world.model, world.data)
    assert held_by(world, "apple", "g1b", "left"), (world.data.body("apple").xpos, sorted(world.touching("apple")))
