"""The flywheel in simulation: two scripted demonstrations recorded by homie-record, π_auto
trained on them by homie-train-auto, then homie-policy drives the robot there by itself
as a SOURCE_AUTO lease holder, until an operator's cockpit takes the robot back."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from tests.e2e.procs import Proc, StateRecorder, cockpit, console_script, robot
from tests.timing import scaled

pytestmark = pytest.mark.e2e
ZERO = "0,0,0,0,0,0,0"
REACH = ("-0.6,0.3,0.2,0.9,0.3,0.2,-0.2", "-0.6,-0.3,-0.2,0.9,-0.3,0.2,0.2")
POLICY, OPERATOR = 901, 77
TARGET = np.array([float(x) for side in REACH for x in side.split(",")])


def run_script(port, tmp_path, name, text):
    path = tmp_path / f"{name}.txt"
    path.write_text(text)
    c = cockpit(port, tmp_path / f"{name}.log", "--input", "script", str(path))
    assert c.wait(timeout=40) == 0, c.output()


def demo(port, tmp_path, k, out, states):
    rec = Proc([console_script("homie-record"), "--connect", f"tcp/127.0.0.1:{port}", "--out", str(out),
                "--task", "reach", "--episodes", "1", "--min-frames", "5", "--duration", "60"],
               tmp_path / f"record{k}.log")
    time.sleep(scaled(1.0))  # the recorder is up and listening
    run_script(port, tmp_path, f"demo{k}",
               f"0 {states.arm_pose()}\n1.5 left_arm={REACH[0]} right_arm={REACH[1]}\n4.0\n")
    assert rec.wait(timeout=20) == 0, rec.output()


def reset(port, tmp_path, k, rec):
    """Back to rest from wherever hold or home left the arms (the engage gate needs that)."""
    run_script(port, tmp_path, f"reset{k}", f"0 {rec.arm_pose()}\n1.0 left_arm={ZERO} right_arm={ZERO}\n2.5\n")


def arms(state, rec):
    names = rec.joint_names
    idx = [names.index(n) for n in names if "shoulder" in n or "elbow" in n or "wrist" in n]
    return np.asarray(state.q)[idx]


def test_recorded_demonstrations_train_a_policy_that_reaches_by_itself(tmp_path, port):
    r = robot(port, tmp_path / "robot.log")
    rec = StateRecorder(port)
    video = Proc([console_script("homie-video"), "--source", "pattern", "--connect", f"tcp/127.0.0.1:{port}"],
                 tmp_path / "video.log")
    data, ckpt = tmp_path / "demos", tmp_path / "pi_auto"
    try:
        rec.wait_ready(r)
        for k in range(2):
            reset(port, tmp_path, k, rec)
            demo(port, tmp_path, k, data, rec)
        trained = Proc([console_script("homie-train-auto"), "--dataset", str(data), "--out", str(ckpt), "--steps",
                        "150", "--batch", "16", "--threads", "1", "--no-progress"], tmp_path / "train.log")
        assert trained.wait(timeout=240) == 0, trained.output()
        summary = json.loads((ckpt / "train.json").read_text())
        assert summary["final_loss"] < 0.5 * summary["first_loss"]
        reset(port, tmp_path, 9, rec)
        start = rec.latest()
        assert np.abs(arms(start, rec)).max() < 0.1  # back at rest before π_auto starts
        stats = tmp_path / "policy.json"
        pol = Proc([console_script("homie-policy"), "--checkpoint", str(ckpt), "--connect", f"tcp/127.0.0.1:{port}",
                    "--source-id", str(POLICY), "--duration", "40", "--json", str(stats)], tmp_path / "policy.log")
        driven = rec.wait_for(lambda s: s.lease_auto and s.mode == "auto", timeout=30)
        assert driven is not None, pol.output()
        near = rec.wait_for(lambda s: s.lease_auto and np.abs(arms(s, rec) - TARGET).max() < 0.15, timeout=15)
        closest = min(np.abs(arms(s, rec) - TARGET).max() for s in rec.snapshot() if s.lease_auto and s.mode == "auto")
        assert near is not None, f"π_auto got within {closest:.3f} rad of the demonstrated pose"

        # An operator takes over while the policy is still sending: from then on the robot
        # takes nothing from the policy and goes where the operator says; the policy, seeing
        # another holder, stops sending.
        script = tmp_path / "operator.txt"
        script.write_text(f"0 {rec.arm_pose()}\n2.0 left_arm={ZERO} right_arm={ZERO}\n8.0\n")
        op = cockpit(port, tmp_path / "operator.log", "--input", "script", str(script), "--source-id", str(OPERATOR))
        took = rec.wait_for(lambda s: s.lease_holder == OPERATOR and not s.lease_auto, timeout=20)
        assert took is not None, op.output()
        home = rec.wait_for(lambda s: s.lease_holder == OPERATOR and np.abs(arms(s, rec)).max() < 0.15, timeout=20)
        assert home is not None, "the robot did not follow the operator to rest"
        time.sleep(scaled(0.5))
        after = [s for s in rec.snapshot() if s.t_ns > took.t_ns]  # the operator still holds: its script runs 8 s
        assert after and all(s.lease_holder == OPERATOR for s in after)
        assert any(s.cmd is not None and s.cmd.source_id == OPERATOR for s in after)
        # a state may still echo the policy's last packet, but none accepted after the takeover
        late = [s.cmd for s in after if s.cmd is not None and s.cmd.source_id != OPERATOR and s.cmd.t_recv_ns >= took.t_ns]
        assert not late, late[:3]
        # The policy's packets already on their way when it saw the takeover are refused; then none
        # come (50 Hz: a second of sending on would be 50 more).
        refused_then = rec.latest().counters["rejected"]["not_owner"]
        time.sleep(scaled(1.0))
        assert rec.latest().counters["rejected"]["not_owner"] == refused_then, "the policy kept sending"
        assert refused_then - took.counters["rejected"]["not_owner"] < 25
        assert pol.p.poll() is None, "the policy stopped instead of standing by"
        # The operator's script ends and its cockpit releases the lease: the policy does not take it back.
        assert op.wait(timeout=40) == 0, op.output()
        freed = rec.wait_for(lambda s: s.lease_holder is None, timeout=5)
        assert freed is not None
        time.sleep(scaled(2.0))
        assert all(s.lease_holder != POLICY for s in rec.snapshot() if s.t_ns >= freed.t_ns), "the policy took it back"
        assert rec.latest().counters["rejected"]["not_owner"] == refused_then
        assert pol.p.poll() is None
        pol.stop()
    finally:
        video.stop()
        rec.close()
        r.stop()
