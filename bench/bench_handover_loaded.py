"""The scripted apple handover (`deploy/launch/handover.sh`) on a loaded machine, N times.

    python bench/bench_handover_loaded.py [--repeat 5] [--load 4] [--json bench/results/handover_loaded.json]

The launcher's two cockpits play their scripts on the world's simulated clock
(`--clock sim`); beside them run `--load` CPU-bound processes. A run succeeds when, as
both scripts end, the apple is off the floor in g1b's left hand and touches nothing else
(judged from the world's own state, the qpos the robots publish). Printed per run: the
simulation's real-time factor while the scripts played.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco  # noqa: E402

from bench.loaded import repeat_beside_load, report  # noqa: E402
from homie_common.keys import RobotKeys  # noqa: E402
from homie_common.profiles import load_profile  # noqa: E402
from homie_common.session import ZenohOptions, open_session  # noqa: E402
from homie_common.state import RobotState, unpack_sim_state  # noqa: E402
from homie_robot.backends.shared_world import SharedWorld  # noqa: E402
from homie_robot.rehearse import held_by  # noqa: E402
from homie_sim.scene import HANDOVER  # noqa: E402
from tests.conftest import free_port  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


class Watch:
    """g1b's newest sim state, and every real-time factor g1a reports."""

    def __init__(self, endpoint: str) -> None:
        self.session = open_session(ZenohOptions(connect=[endpoint]))
        self.qpos = None
        self.rtf: list[float] = []
        self._lock = threading.Lock()
        self._subs = [self.session.declare_subscriber(RobotKeys("g1b").sim_state, self._on_sim),
                      self.session.declare_subscriber(RobotKeys("g1a").state, self._on_state)]

    def _on_sim(self, sample) -> None:
        qpos = unpack_sim_state(sample.payload.to_bytes())[2]
        with self._lock:
            self.qpos = qpos

    def _on_state(self, sample) -> None:
        rtf = RobotState.from_bytes(sample.payload.to_bytes()).loop.get("rtf")
        if rtf is not None:
            with self._lock:
                self.rtf.append(rtf)

    def close(self) -> None:
        self.session.close()


def one_run(world: SharedWorld, timeout_s: float) -> dict:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = {**os.environ, "HOMIE_ENDPOINT": endpoint}
    t0 = time.monotonic()
    p = subprocess.Popen([str(ROOT / "deploy/launch/handover.sh")], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         text=True, env=env, start_new_session=True)
    watch = Watch(endpoint)
    qpos, lines = None, []
    try:
        for line in p.stdout:
            lines.append(line)
            if "both scripts done" in line:  # before the robots go home and g1b's hand opens
                with watch._lock:
                    qpos = None if watch.qpos is None else watch.qpos.copy()
                break
            if time.monotonic() - t0 > timeout_s:
                break
    finally:
        os.killpg(p.pid, signal.SIGTERM)
        try:
            p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
        rtf = list(watch.rtf)
        watch.close()
    held = False
    if qpos is not None:
        world.data.qpos[:] = qpos
        mujoco.mj_forward(world.model, world.data)
        held = held_by(world, "apple", "g1b", "left")
    return {"ok": bool(held), "seconds": round(time.monotonic() - t0, 1),
            "rtf_median": round(statistics.median(rtf), 3) if rtf else None, "rtf_min": round(float(min(rtf)), 3) if rtf else None,
            "apple": [round(float(x), 3) for x in world.data.body("apple").xpos] if qpos is not None else None,
            "tail": "" if held else "".join(lines)[-1500:]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--load", type=int, default=4, help="CPU-bound processes beside it (default 4)")
    ap.add_argument("--timeout", type=float, default=400.0)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    world = SharedWorld(load_profile("g1"), HANDOVER, ["g1a", "g1b"])
    runs = repeat_beside_load(a.repeat, a.load, lambda: one_run(world, a.timeout), lambda r: (
        f"{'apple in g1b hand' if r['ok'] else 'FAILED'} after {r['seconds']} s, sim at {r['rtf_median']}x real time "
        f"(min {r['rtf_min']}), apple at {r['apple']}"))
    return report("handover", a.load, runs, a.json)


if __name__ == "__main__":
    sys.exit(main())
