"""The π_loco homie ships (trained with homie-train-loco): what `homie-robot --sim` walks with."""

from __future__ import annotations

import json

import numpy as np
import pytest

from homie_robot.backends.mujoco_sim import MujocoBackend
from homie_robot.cli import build_parser, service_config
from homie_robot.loco.evaluate import run_episode
from homie_robot.loco.runner import LocoRunner
from homie_robot.loco.shipped import resolve_policy, shipped_policy


def test_sim_defaults_to_the_shipped_policy_and_hardware_to_none():
    assert resolve_policy(None, "sim") == str(shipped_policy())
    assert resolve_policy(None, "unitree") is None  # a real G1 runs a sim-trained policy only when named
    assert resolve_policy("none", "sim") is None and resolve_policy("None", "unitree") is None
    assert resolve_policy("my.onnx", "unitree") == "my.onnx"
    assert resolve_policy(None, "sim", "handover") is None  # a scene's robots stand in the harness
    assert resolve_policy("my.onnx", "sim", "handover") == "my.onnx"


@pytest.mark.parametrize(("argv", "backend", "policy", "harness"), [
    (["--sim"], "sim", "shipped", False),
    (["--sim", "--policy", "none"], "sim", None, True),
    (["--sim", "--harness"], "sim", "shipped", True),
    (["--backend", "unitree"], "unitree", None, True),
    (["--sim", "--scene", "handover"], "sim", None, True),
])
def test_the_command_line_picks_policy_and_harness(argv, backend, policy, harness):
    cfg = service_config(build_parser().parse_args(argv), "g1a", backend)
    assert cfg.policy == (str(shipped_policy()) if policy == "shipped" else policy)
    assert cfg.harness is harness


def test_the_shipped_policy_passed_stage_a_in_its_own_evaluation():
    ev = json.loads((shipped_policy().parent / "eval.json").read_text())
    s = ev["summary"]
    assert ev["training"]["stage_a"] and s["episodes"] >= 100
    assert s["survival"] >= 0.95 and s["height_error"]["mean"] <= 0.04


@pytest.fixture(scope="module")
def rig(g1):
    return LocoRunner.from_checkpoint(shipped_policy(), g1), MujocoBackend(g1, harness=False)


def test_it_stands_then_squats_to_0_44_and_rises_without_the_harness(rig):
    def cmd(t):
        return np.array([0, 0, 0, 0.44 if 4.0 <= t < 10.0 else 0.74])

    r = run_episode(*rig, cmd, None, 16.0, keep_trace=True)
    t, h = np.array(r.trace["t"]), np.array(r.trace["h"])
    assert r.survived, r.summary()
    assert np.abs(h[(t >= 2) & (t < 4)] - 0.74).mean() <= 0.04
    assert np.abs(h[(t >= 8) & (t < 10)] - 0.44).mean() <= 0.08  # docs/locomotion.md: HOMIE's reaches 0.441
    assert np.abs(h[t >= 14] - 0.74).mean() <= 0.04


def test_it_walks_forward_when_asked_for_0_8(rig):
    # Iteration 4 950 walks 0.37 m/s at a 0.8 command, 0.62 at 1.2, 0.13 at 0.5 and not at
    # all at 0.4 (docs/locomotion.md: slow walking is missing). HOMIE's checkpoint walks 0.77 at 0.8.
    r = run_episode(*rig, lambda t: np.array([0.8, 0, 0, 0.74]), None, 8.0, keep_trace=True)
    vx = np.array(r.trace["vx"])[150:]  # after 3 s
    assert r.survived and vx.mean() >= 0.2, vx.mean()
