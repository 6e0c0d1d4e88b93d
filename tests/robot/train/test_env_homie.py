"""The training env agrees with the runner: HOMIE's released checkpoint walks in it.

If the env's observation layout, scales, gains or height definition drifted from the
runner's, this policy (trained elsewhere on the same interface) would fall at once. Test
data only (CC BY-NC-SA, not shipped; `HOMIE_DEPLOY_ONNX`, tests/homie_checkpoint.py): skips without it.
"""

from __future__ import annotations


import numpy as np
import pytest
from homie_train_loco.config import TrainConfig
from homie_train_loco.env import VecEnv

from tests.homie_checkpoint import CKPT, ENV  # noqa: E402
# The training env is checked against HOMIE's released policy (CC BY-NC-SA, not shipped here).
pytestmark = pytest.mark.skipif(not CKPT.is_file(), reason=(
    f"compares the training env with HOMIE's released checkpoint, which is not at {CKPT} (CC BY-NC-SA, "
    f"not shipped): download deploy.onnx from HOMIE's release and set {ENV}=PATH"))
ort = pytest.importorskip("onnxruntime", reason="needs the onnx extra: pip install -e '.[onnx]'")


def test_released_checkpoint_stands_walks_and_squats_in_the_training_env():
    cfg = TrainConfig()
    cfg.env.num_envs = 32
    cfg.randomization.enabled = False  # the interface is under test here, not robustness to the draws
    cfg.curriculum.initial_ratio = 0.5
    env = VecEnv(cfg, np.random.default_rng(0))
    sess = ort.InferenceSession(str(CKPT), providers=["CPUExecutionProvider"])
    obs, _ = env.observe()
    falls, sums = 0, {}
    for _ in range(250):  # 5 s, one command change
        r = env.step(sess.run(["output"], {"input": obs})[0])
        obs = r.obs
        falls += int((r.done & ~r.timeout).sum())
        for k in ("track_vx", "track_height"):
            sums[k] = sums.get(k, 0.0) + float(r.terms[k].mean()) / 250
    assert falls <= 2, falls  # a broken layout fells all of them
    assert sums["track_vx"] > 0.75 and sums["track_height"] > 0.8, sums
    env.close()
