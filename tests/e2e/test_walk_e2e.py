"""Walking through the real packet path: a scripted cockpit commands vx, the robot process walks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.e2e.procs import StateRecorder, cockpit, robot
from tests.robot.test_loco_homie import CKPT

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not CKPT.is_file(), reason=f"HOMIE's released checkpoint (test data) is not at {CKPT}"),
]
pytest.importorskip("onnxruntime", reason="ONNX checkpoints need the onnx extra: pip install -e '.[onnx]'")


def test_cockpit_vx_makes_the_robot_walk(tmp_path, port):
    proc = robot(port, tmp_path / "robot.log", "--policy", str(CKPT))
    rec = StateRecorder(port)
    try:
        rec.wait_ready(proc)
        script = tmp_path / "walk.txt"
        script.write_text("0 vx=0 height=0.74\n2 vx=0\n2.5 vx=0.5\n10 vx=0.5\n10.5 vx=0\n12\n")
        stats = tmp_path / "stats.json"
        c = cockpit(port, tmp_path / "cockpit.log", "--input", "script", str(script), "--json", str(stats))
        assert c.wait(timeout=40) == 0, c.output()
        t0 = json.loads(stats.read_text())["first_send_ns"]
        states = rec.snapshot()
        walking = [s for s in states if t0 + 5e9 <= s.t_ns <= t0 + 10e9 and s.base_vel is not None]
        assert len(walking) > 100
        vx = np.mean([s.base_vel[0] for s in walking])  # started facing +x; yaw drift is small over 10 s
        assert vx >= 0.35, f"mean vx {vx:.2f} m/s"
        assert all(s.mode == "teleop" for s in walking)
        assert states[-1].base_height > 0.6  # still standing after it stopped
    finally:
        rec.close()
        proc.stop()
