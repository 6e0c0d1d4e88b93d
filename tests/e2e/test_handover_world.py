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
from homie_sim.scene import HANDOVER, build_spec, get_scene
from homie_common.session import ZenohOptions, open_session
from homie_common.state import unpack_sim_state
from homie_robot.backends.shared_world import SharedWorld
from homie_robot.rehearse import held_by
from tests import reaper
from tests.e2e.procs import Proc, StateRecorder, console_script
from tests.timing import time_scale

pytestmark = pytest.mark.e2e
ZERO = "0,0,0,0,0,0,0"
# g1a's right arm stays clear of the pedestal at its right hand, all the way there
POSES = {"g1a": ("-0.6,0.3,0.2,0.9,0.3,0.2,-0.2", "-0.9,-0.1,-0.2,0.6,-0.3,0.2,0.2"),
         "g1b": ("-0.2,0.8,-0.3,1.3,-0.4,-0.3,0.3", "0.3,-0.5,0.4,0.6,0.5,-0.2,-0.3")}
SOURCES = {"g1a": 101, "g1b": 202}
SCRIPTS = Path(__file__).resolve().parents[2] / "src" / "homie_drive" / "scripts"


class SimStates:
    """The newest sim state each robot published."""

    def __init__(self, port: int, robots: list[str]) -> None:
        self.session = open_session(ZenohOptions(connect=[f"tcp/127.0.0.1:{port}"]))
        self.latest: dict[str, tuple] = {}
        self._lock = threading.Lock()
        self._subs = [self.session.declare_subscriber(RobotKeys(r).sim_state, self._on(r)) for r in robots]
        reaper.closer(self.close)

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


class HandoverRun:
    """`homie-robot --sim --scene handover` with a state recorder and the sim state of each robot."""

    def __init__(self, tmp_path: Path, port: int, *robot_args: str) -> None:
        self.tmp_path, self.port = tmp_path, port
        self.proc = Proc([console_script("homie-robot"), "--sim", "--scene", "handover", "--listen",
                          f"tcp/127.0.0.1:{port}", *robot_args], tmp_path / "robots.log")
        self.rec = {r: StateRecorder(port, r) for r in SOURCES}
        self.sims = SimStates(port, list(SOURCES))
        self.cockpits: list[Proc] = []

    def __enter__(self) -> HandoverRun:
        try:
            for r in self.rec.values():
                r.wait_ready(self.proc)
        except BaseException:  # `with` runs __exit__ only after __enter__ returned: stop the robots here
            self.__exit__()
            raise
        return self

    def drive(self, scripts: dict[str, Path], timeout: float) -> None:
        """One scripted cockpit per robot, their scripts in step on the world's simulated clock
        (--clock sim --start-at); returns when every script has ended. Started one after the
        other, each cockpit would begin its script when it is up: under load seconds apart, and
        the handover's grasp misses (run 1 of 3 beside two busy cores); on the wall clock a
        simulation running below real time meets the hands early or late."""
        sim_now = self.rec["g1a"].latest().loop["sim_time_ms"] / 1000
        start_at = sim_now + 6.0 * time_scale()  # simulated seconds: time for both cockpits to come up
        for rid, script in scripts.items():
            self.cockpits.append(Proc([console_script("homie-cockpit"), "--robot", rid, "--connect",
                                       f"tcp/127.0.0.1:{self.port}", "--source-id", str(SOURCES[rid]),
                                       "--clock", "sim", "--start-at", f"{start_at:.3f}", "--input", "script",
                                       str(script)], self.tmp_path / f"cockpit-{rid}.log"))
        for c in self.cockpits:
            assert c.wait(timeout=timeout) == 0, c.output()

    def __exit__(self, *exc) -> None:
        for c in self.cockpits:
            c.stop()
        for r in self.rec.values():
            r.close()
        self.sims.close()
        self.proc.stop()


def test_two_operators_drive_two_robots_in_one_world(tmp_path, port, g1):
    world_model = build_spec(g1, get_scene("handover"), ["g1a", "g1b"]).compile()
    with HandoverRun(tmp_path, port) as run:
        scripts = {}
        for rid, (left, right) in POSES.items():
            scripts[rid] = tmp_path / f"{rid}.txt"
            scripts[rid].write_text(f"0 left_arm={ZERO} right_arm={ZERO}\n1.0 left_arm={left} right_arm={right}\n4.0\n")
        run.drive(scripts, timeout=40)
        proc, rec, sims = run.proc, run.rec, run.sims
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
        proc.terminate_and_time(signal.SIGTERM)  # how fast: bench/bench_reaction.py
    assert proc.p.returncode == 0, proc.output()


@pytest.mark.parametrize("speed", ["1", "0.5"])
def test_two_scripted_operators_hand_the_apple_over(tmp_path, port, g1, speed):
    """handover_a.txt on g1a's cockpit, handover_b.txt on g1b's, through Zenoh into one world;
    also with the simulation at half real time (`--speed 0.5`, as a machine too slow for it
    runs): on the simulated clock the scripts still meet as rehearsed. (On the wall clock the
    half-speed run drops the apple: tried once, it failed.)"""
    with HandoverRun(tmp_path, port, "--speed", speed) as run:
        run.drive({rid: SCRIPTS / f"handover_{rid[-1]}.txt" for rid in SOURCES}, timeout=60 / float(speed))
        rtf = run.rec["g1a"].latest().loop.get("rtf")
        # The robot says how fast it runs: never faster than asked (slower is the machine, not the robot).
        assert 0 < rtf <= float(speed) * 1.2, rtf
        time.sleep(1.5)  # the robots hold the scripts' last targets: the apple must stay put
        qpos = run.sims.get("g1b")[2]
    world = SharedWorld(g1, HANDOVER, list(SOURCES))
    world.data.qpos[:] = qpos
    mujoco.mj_forward(world.model, world.data)
    assert held_by(world, "apple", "g1b", "left"), (world.data.body("apple").xpos, sorted(world.touching("apple")))
