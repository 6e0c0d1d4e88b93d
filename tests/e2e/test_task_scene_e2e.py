"""`homie-robot --sim --scene pick-place`: one G1 on π_loco among seeded props, the task's
status in the sim state, and a reset that only the lease holder can make."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from homie_common.keys import RobotKeys
from homie_common.state import unpack_sim_state, unpack_sim_task
from homie_sim.scene import build_spec
from homie_sim.tasks import PICK_PLACE, free_qpos_adr, layout
from tests import reaper
from tests.e2e.procs import Proc, StateRecorder, console_script
from tests.e2e.test_lease_e2e import holding, lease_cli
from tests.timing import scaled

pytestmark = pytest.mark.e2e


class SimStream:
    """The newest sim state of g1a: (qpos, task)."""

    def __init__(self, rec: StateRecorder) -> None:
        self.latest = None
        self._lock = threading.Lock()
        self._sub = rec.session.declare_subscriber(RobotKeys("g1a").sim_state, self._on)
        reaper.closer(self._sub.undeclare)

    def _on(self, sample) -> None:
        raw = sample.payload.to_bytes()
        with self._lock:
            self.latest = (unpack_sim_state(raw)[2], unpack_sim_task(raw))

    def wait_for(self, cond, timeout: float):
        end = time.monotonic() + scaled(timeout)
        while time.monotonic() < end:
            with self._lock:
                got = self.latest
            if got is not None and cond(*got):
                return got
            time.sleep(0.02)
        return None


def reset(port, source, secret, *seed):
    return lease_cli(port, "reset", "--source-id", str(source), *(["--secret", secret] if secret else []), *seed)


def test_a_task_scene_stands_on_pi_loco_and_only_the_holder_resets_it(tmp_path, port, g1):
    proc = Proc([console_script("homie-robot"), "--sim", "--scene", "pick-place", "--seed", "3",
                 "--listen", f"tcp/127.0.0.1:{port}"], tmp_path / "robot.log")
    rec = StateRecorder(port)
    try:
        rec.wait_ready(proc)
        sims = SimStream(rec)
        got = sims.wait_for(lambda q, task: task is not None, timeout=10)
        assert got is not None, proc.output()
        _, task = got
        assert (task.name, task.seed, task.episode, task.success) == ("pick-place", 3, 0, False)
        time.sleep(3.0)  # no harness: π_loco keeps it up among the table and props
        s = rec.latest()
        assert s.mode != "damping" and s.base_height > 0.65, (s.mode, s.reason, s.base_height)

        refused = reset(port, 5, None, "--seed", "9")  # no lease, no secret: the CLI itself refuses
        assert refused.returncode == 2 and "needs --secret" in refused.stderr
        holder, secret = holding(port, 44)
        wrong = reset(port, 44, "00" * 16, "--seed", "9")
        assert wrong.returncode == 1 and "only the lease holder" in json.loads(wrong.stdout)["reason"]
        ok = reset(port, 44, secret, "--seed", "9")
        assert ok.returncode == 0, ok.stdout + ok.stderr
        want = layout(PICK_PLACE, 9)["can"]
        got = sims.wait_for(lambda q, task: task.seed == 9 and task.episode == 1, timeout=5)
        assert got is not None
        qpos = got[0]
        a, _ = free_qpos_adr(build_spec(g1, PICK_PLACE.scene, ["g1a"]).compile(), "can")
        assert np.allclose(qpos[a:a + 3], (want.x, want.y, want.z), atol=0.01)  # where seed 9 puts it
        time.sleep(2.0)
        s = rec.latest()
        assert s.mode != "damping" and s.base_height > 0.65, (s.mode, s.reason, s.base_height)
        holder.terminate()
        holder.wait(timeout=scaled(10))
    finally:
        rec.close()
        proc.stop()
    assert "scene reset by source 44: episode 1, seed 9" in proc.output()


def test_reset_is_refused_where_no_task_runs(tmp_path, port):
    proc = Proc([console_script("homie-robot"), "--sim", "--policy", "none", "--listen", f"tcp/127.0.0.1:{port}"],
                tmp_path / "robot.log")
    rec = StateRecorder(port)
    try:
        rec.wait_ready(proc)
        holder, secret = holding(port, 45)
        r = reset(port, 45, secret)
        assert r.returncode == 1 and "reset is for simulated task scenes" in json.loads(r.stdout)["reason"]
        holder.terminate()
        holder.wait(timeout=scaled(10))
    finally:
        rec.close()
        proc.stop()
