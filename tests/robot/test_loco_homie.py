"""The released HOMIE G1 checkpoint on our MuJoCo G1 (the behaviour docs/locomotion.md states).

Test data only (CC BY-NC-SA, not shipped; `HOMIE_DEPLOY_ONNX`, tests/homie_checkpoint.py): on a machine without it
these tests skip, saying so; the runner itself is covered by tests that need no weights.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from homie_robot.backends.mujoco_sim import MujocoBackend
from homie_robot.loco.evaluate import (EvalConfig, UpperBodySampler, evaluation_episode, interpolated, run_episode,
                                       squat_sweep)
from homie_robot.loco.runner import LocoRunner

from tests.homie_checkpoint import CKPT, ENV  # noqa: E402
# HOMIE's deploy.onnx is CC BY-NC-SA, so this repository cannot ship it: these tests score it and
# need the user's own download.
pytestmark = pytest.mark.skipif(not CKPT.is_file(), reason=(
    f"scores HOMIE's released checkpoint, which is not at {CKPT} (CC BY-NC-SA, not shipped): "
    f"download deploy.onnx from HOMIE's release and set {ENV}=PATH"))
pytest.importorskip("onnxruntime", reason="ONNX checkpoints need the onnx extra: pip install -e '.[onnx]'")


@pytest.fixture(scope="module")
def rig(g1):
    return LocoRunner.from_checkpoint(CKPT, g1), MujocoBackend(g1, harness=False)


def const(v):
    v = np.array(v, dtype=float)
    return lambda t: v


def test_stands_20_s_at_0_74(rig):
    r = run_episode(*rig, const([0, 0, 0, 0.74]), None, 20.0)
    assert r.survived and r.height_error <= 0.01, r.summary()


def test_walks_forward_at_0_5(rig):
    r = run_episode(*rig, const([0.5, 0, 0, 0.74]), None, 10.0, keep_trace=True)
    vx = np.array(r.trace["vx"])[200:]  # after 4 s
    assert r.survived and vx.mean() >= 0.4, vx.mean()


def test_turns_at_0_5(rig):
    r = run_episode(*rig, const([0, 0, 0.5, 0.74]), None, 10.0, keep_trace=True)
    yaw = np.array(r.trace["yaw"])[200:]
    assert r.survived and yaw.mean() >= 0.4, yaw.mean()


def test_squats_to_0_34_and_back(rig):
    def cmd(t):
        return np.array([0, 0, 0, 0.34 if 2.0 <= t < 9.0 else 0.74])

    r = run_episode(*rig, cmd, None, 16.0, keep_trace=True)
    t, h = np.array(r.trace["t"]), np.array(r.trace["h"])
    low, back = h[(t >= 6) & (t < 9)], h[t >= 13]
    assert r.survived
    assert np.abs(low - 0.34).mean() <= 0.02, low.mean()
    assert np.abs(back - 0.74).mean() <= 0.02, back.mean()


def test_the_squat_sweep_reports_the_heights_and_knees_it_reached(rig):
    stand, low = squat_sweep(*rig, [0.74, 0.34], hold_s=5.0)
    assert stand.survived and low.survived
    assert stand.reached == pytest.approx(0.74, abs=0.02) and low.reached == pytest.approx(0.34, abs=0.02)
    assert low.knee > stand.knee + 1.0  # docs/locomotion.md: HOMIE folds its knees to squat (2.4 rad at 0.34 m)


def test_eval_loco_writes_the_squat_sweep_into_its_json(tmp_path):
    from homie_robot.loco.eval_cli import SWEEP_HEIGHTS, main

    out = tmp_path / "eval.json"
    assert main(["--policy", str(CKPT), "--episodes", "1", "--squat-sweep", "--json", str(out)]) == 0
    sweep = json.loads(out.read_text())["squat_sweep"]
    assert [p["command"] for p in sweep] == SWEEP_HEIGHTS
    assert all(abs(p["reached"] - p["command"]) < 0.04 for p in sweep if p["command"] >= 0.34), sweep


def test_walking_with_random_arm_poses_every_second_survives_10_of_10(rig, g1):
    runner, backend = rig
    rng = np.random.default_rng(0)
    results = []
    for _ in range(10):
        upper = UpperBodySampler(g1, rng, ratio=1.0)
        arms = interpolated(1.0, upper, g1.default_pose[upper.idx])
        results.append(run_episode(runner, backend, const([0.5, 0, 0, 0.74]), arms, 20.0))
    assert sum(r.survived for r in results) == 10, [r.living_time_s for r in results]


def test_evaluation_episode_scores_are_sane(rig):
    r = evaluation_episode(*rig, EvalConfig(), np.random.default_rng(1))
    assert 0 < r.living_time_s <= 20.0 and np.isfinite(r.height_error)
