"""LeRobot's own ACT, trained by stock `lerobot-train` on a homie-record dataset, drives the
simulated robot through `homie-policy`, as a SOURCE_AUTO lease holder.

Small on purpose: two short demonstrations and a few training steps, so the policy is not
good at anything; what is tested is the path (recording -> LeRobot training -> LeRobot
checkpoint -> homie-policy -> packets the robot accepts in `auto`). Runs in the Python 3.12
that `HOMIE_LEROBOT_PYTHON` names, with 'lerobot[training]==0.6.1' and homie installed.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from tests.e2e.procs import Proc, StateRecorder, robot
from tests.policy.test_recorder_e2e import drive, pattern_camera, recorder, wait_saved
from homie_common.video import VideoReceiver
from tests.timing import scaled, wait_until

PYTHON = os.environ.get("HOMIE_LEROBOT_PYTHON")
pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(not PYTHON, reason="LeRobot 0.6.1 needs Python 3.12, not this environment's: set "
                       "HOMIE_LEROBOT_PYTHON to a Python 3.12 with homie and 'lerobot[training]==0.6.1' "
                       "(deploy/lerobot/check.sh makes one)"),
]

ACT_SMALL = ["--policy.type=act", "--policy.chunk_size=10", "--policy.n_action_steps=10", "--policy.dim_model=64",
             "--policy.dim_feedforward=128", "--policy.n_encoder_layers=1", "--policy.n_decoder_layers=1",
             "--policy.pretrained_backbone_weights=null", "--policy.device=cpu", "--policy.push_to_hub=false"]


def test_a_lerobot_act_checkpoint_drives_the_robot(tmp_path, port):
    bin_dir = Path(PYTHON).parent
    data = tmp_path / "demos"
    r = robot(port, tmp_path / "robot.log")
    states = StateRecorder(port)
    video = pattern_camera(port, tmp_path / "video.log", "--size", "320x240")
    try:
        states.wait_ready(r)
        camera = VideoReceiver(states.session, "g1a", "head")
        assert wait_until(camera.latest, 30), video.output()  # the camera is live before anyone drives
        camera.close()
        rec = recorder(port, data, tmp_path / "record.log")
        for n in (1, 2):  # two small motions about the rest pose: the policy's output passes the engage gate
            drive(port, tmp_path, states, "zero")
            assert wait_saved(data, n), rec.output()
        rec.stop()
        train = subprocess.run([str(bin_dir / "lerobot-train"), "--dataset.repo_id=local/homie", f"--dataset.root={data}",
                                "--dataset.video_backend=pyav", *ACT_SMALL, "--steps=4", "--batch_size=2",
                                "--num_workers=0", "--save_freq=4", "--log_freq=1", "--wandb.enable=false",
                                f"--output_dir={tmp_path / 'act'}"], capture_output=True, text=True, timeout=scaled(600))
        assert train.returncode == 0, train.stdout[-2000:] + train.stderr[-3000:]
        ckpt = tmp_path / "act/checkpoints/last/pretrained_model"
        assert (ckpt / "model.safetensors").is_file()
        stats = tmp_path / "policy.json"
        policy = Proc([str(bin_dir / "homie-policy"), "--checkpoint", str(ckpt), "--connect", f"tcp/127.0.0.1:{port}",
                       "--duration", "8", "--json", str(stats)], tmp_path / "policy.log")
        assert policy.wait(120) == 0, policy.output()
        report = json.loads(stats.read_text())
        seen = states.snapshot()
    finally:
        video.stop()
        states.close()
        r.stop()
    assert report["inferences"] > 3, report
    driven = [s for s in seen if s.mode == "auto" and s.lease_name == "pi_auto"]
    assert driven, sorted({(s.mode, s.reason) for s in seen})
    assert driven[-1].counters["accepted"] > driven[0].counters["accepted"]  # the policy's packets kept coming in
