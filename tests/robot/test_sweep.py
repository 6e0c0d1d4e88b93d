"""eval-loco --sweep on real MuJoCo physics, with the shipped π_loco."""

import json

from homie_robot.backends.mujoco_sim import MujocoBackend
from homie_robot.loco.runner import LocoRunner
from homie_robot.loco.shipped import shipped_policy
from homie_robot.loco.sweep import Held, checks, held, push, sweep_commands, sweep_table


def shipped(g1):
    return LocoRunner.from_checkpoint(shipped_policy(), g1)


def test_the_sweep_lists_the_commands_a_driver_uses():
    cmds = sweep_commands()
    vx = sorted(h.value for h in cmds if h.axis == "vx" and h.command[3] == 0.74)
    assert vx == [-0.5, -0.4, -0.3, -0.2, -0.1, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
    assert sorted(h.value for h in cmds if h.axis == "yaw")[:2] == [-0.8, -0.7] and len(cmds) == 35
    assert {h.command[3] for h in cmds} == {0.74, 0.64, 0.55}


def test_a_command_the_policy_does_not_follow_fails_the_check(g1):
    """The shipped policy does not turn in place (docs/locomotion.md): 0.5 rad/s held gives almost nothing."""
    backend = MujocoBackend(g1, harness=False)
    r = held(shipped(g1), backend, Held("yaw", (0.0, 0.0, 0.5, 0.74)), hold_s=4.0, settle_s=2.0, stop_s=1.0,
             upper_at=None, arms="rest")
    assert r.survived_hold and r.survived_stop and abs(r.reached) < 0.35
    c = checks([r], [])
    assert c["tracked"] == 0 and c["missed"] and "yaw +0.5" in c["missed"][0]
    assert "| rest | yaw |" in sweep_table({"held": [vars(r)], "checks": c})
    json.dumps(vars(r))


def test_a_hard_push_knocks_the_robot_over_and_none_does_not(g1):
    backend = MujocoBackend(g1, harness=False)
    runner = shipped(g1)
    assert push(runner, backend, "standing", "front", newton=0.0, at_s=1.0, after_s=1.0).upright
    assert not push(runner, backend, "standing", "left", newton=600.0, duration_s=0.3, at_s=1.0, after_s=2.0).upright
