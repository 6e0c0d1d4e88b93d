"""Stock `lerobot-teleoperate` drives `homie-robot --sim` through homie's two LeRobot plugins
(plugins/lerobot_robot_homie, plugins/lerobot_teleoperator_homie): a homie script as the
LeRobot teleoperator, the homie robot as the LeRobot robot, through the robot's lease,
engage gate and tagged packets.

Runs in the Python 3.12 that `HOMIE_LEROBOT_PYTHON` names, with lerobot 0.6.1, homie and
both plugins installed there (`pip install -e . -e plugins/lerobot_robot_homie -e
plugins/lerobot_teleoperator_homie`); skipped where there is none.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.e2e.procs import Proc, StateRecorder, console_script, robot
from tests.timing import scaled

PYTHON = os.environ.get("HOMIE_LEROBOT_PYTHON")
pytestmark = [pytest.mark.e2e, pytest.mark.skipif(
    not PYTHON, reason="LeRobot 0.6.1 needs Python 3.12, not this environment's: set HOMIE_LEROBOT_PYTHON to a "
    "Python 3.12 with lerobot 0.6.1, homie and plugins/lerobot_*_homie installed (docs/pi-auto.md)")]
ZERO = "0,0,0,0,0,0,0"
LEFT, RIGHT = "-0.6,0.3,0.2,0.9,0.3,0.2,-0.2", "-0.6,-0.3,-0.2,0.9,-0.3,0.2,0.2"


def test_lerobot_teleoperate_drives_the_simulated_robot(tmp_path, port):
    script = tmp_path / "reach.txt"
    script.write_text(f"0 left_arm={ZERO} right_arm={ZERO}\n1.0 left_arm={LEFT} right_arm={RIGHT}\n8\n")
    target = np.array([float(x) for side in (LEFT, RIGHT) for x in side.split(",")])
    r = robot(port, tmp_path / "robot.log", "--policy", "none")
    rec = StateRecorder(port)
    try:
        rec.wait_ready(r)
        teleoperate = Path(PYTHON).parent / "lerobot-teleoperate"
        out = subprocess.run([str(teleoperate), "--robot.type=homie", f"--robot.connect=tcp/127.0.0.1:{port}",
                              "--robot.camera=null", "--teleop.type=homie", f"--teleop.arg={script}", "--fps=30",
                              "--teleop_time_s=6"], capture_output=True, text=True, timeout=scaled(120),
                             stdin=subprocess.DEVNULL)
        assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
        names = rec.joint_names
        arm = [names.index(n) for n in names if "shoulder" in n or "elbow" in n or "wrist" in n]
        driven = [s for s in rec.snapshot() if s.mode == "teleop" and s.lease_name == "lerobot"]
        assert driven, "the robot was never driven by the LeRobot plugin"
        assert np.abs(np.asarray(driven[-1].q)[arm] - target).max() < 0.05  # the arms followed
        assert rec.latest().lease_holder is None  # disconnect released the lease
    finally:
        rec.close()
        r.stop()


LOAD = """
import json, sys
from lerobot.datasets.lerobot_dataset import LeRobotDataset
ds = LeRobotDataset("local/homie_plugins", root=sys.argv[1], video_backend="pyav")
it = ds[len(ds) - 1]
print(json.dumps({"episodes": ds.num_episodes, "frames": ds.num_frames, "cameras": list(ds.meta.video_keys),
                  "image": list(it["observation.images.head"].shape), "action": len(it["action"])}))
"""


def test_lerobot_record_records_through_the_plugins(tmp_path, port):
    """Stock `lerobot-record`: the homie script drives the simulated robot, the head camera
    comes over homie's wire, and LeRobot's own dataset class reads back what it wrote."""
    script = tmp_path / "reach.txt"
    script.write_text(f"0 left_arm={ZERO} right_arm={ZERO}\n1.0 left_arm={LEFT} right_arm={RIGHT}\n8\n")
    r = robot(port, tmp_path / "robot.log", "--policy", "none")
    rec = StateRecorder(port)
    video = Proc([console_script("homie-video"), "--source", "pattern", "--size", "320x240", "--connect",
                  f"tcp/127.0.0.1:{port}"], tmp_path / "video.log")
    root = tmp_path / "lerobot_ds"
    try:
        rec.wait_ready(r)
        record = Path(PYTHON).parent / "lerobot-record"
        out = subprocess.run([str(record), "--robot.type=homie", f"--robot.connect=tcp/127.0.0.1:{port}",
                              "--robot.width=320", "--robot.height=240", "--teleop.type=homie", f"--teleop.arg={script}",
                              "--dataset.repo_id=local/homie_plugins", f"--dataset.root={root}", "--dataset.fps=30",
                              "--dataset.num_episodes=1", "--dataset.episode_time_s=5", "--dataset.reset_time_s=1",
                              "--dataset.push_to_hub=false", "--dataset.single_task=reach", "--display_data=false"],
                             capture_output=True, text=True, timeout=scaled(180), stdin=subprocess.DEVNULL)
        assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
        assert any(s.lease_name == "lerobot" and s.mode == "teleop" for s in rec.snapshot())
        got = subprocess.run([PYTHON, "-c", LOAD, str(root)], capture_output=True, text=True, timeout=scaled(120))
        assert got.returncode == 0, got.stderr[-2000:]
        ds = json.loads(got.stdout.strip().splitlines()[-1])
        assert ds["episodes"] == 1 and ds["frames"] >= 60 and ds["cameras"] == ["observation.images.head"], ds
        assert ds["image"] == [3, 240, 320] and ds["action"] == 32, ds  # 14 arm + 14 hand joints + C_t
    finally:
        video.stop()
        rec.close()
        r.stop()
