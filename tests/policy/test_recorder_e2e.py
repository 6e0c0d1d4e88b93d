"""homie-record with real processes: two driven stretches become two episodes, and a
recorder killed mid-episode leaves the earlier episodes readable and extendable."""

from __future__ import annotations

import json
import signal
import time

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest

from tests.e2e.procs import Proc, StateRecorder, cockpit, console_script, robot
from tests.timing import scaled

pytestmark = pytest.mark.e2e
ZERO = "0,0,0,0,0,0,0"
POSES = {
    "zero": (ZERO, ZERO),
    "a": ("-0.6,0.3,0.2,0.9,0.3,0.2,-0.2", "-0.6,-0.3,-0.2,0.9,-0.3,0.2,0.2"),
    "b": ("-0.2,0.8,-0.3,1.3,-0.4,-0.3,0.3", "0.3,-0.5,0.4,0.6,0.5,-0.2,-0.3"),
}


def script(tmp_path, here, name, seconds=4.5):
    """Start where the arms are (`here`: the engage gate refuses a jump), then move to `name`."""
    left, right = POSES[name]
    path = tmp_path / f"to-{name}-{time.monotonic_ns()}.txt"
    path.write_text(f"0 {here}\n1.0 left_arm={left} right_arm={right}\n{seconds}\n")
    return path


def pose(name):
    return np.array([float(x) for side in POSES[name] for x in side.split(",")], dtype=np.float32)


def pattern_camera(port, log, *extra):
    """`homie-video --source pattern`: a head camera for the recorder, no renderer needed."""
    return Proc([console_script("homie-video"), "--source", "pattern", *extra, "--connect", f"tcp/127.0.0.1:{port}"], log)


def recorder(port, out, log, *extra):
    return Proc([console_script("homie-record"), "--connect", f"tcp/127.0.0.1:{port}", "--out", str(out),
                 "--task", "hold a pose", "--min-frames", "5", "--duration", "90", *extra], log)


def drive(port, tmp_path, states, name):
    c = cockpit(port, tmp_path / f"cockpit-{name}-{time.monotonic_ns()}.log", "--input", "script",
                str(script(tmp_path, states.arm_pose(), name)))
    assert c.wait(timeout=40) == 0, c.output()


def saved(out) -> int:
    try:
        return json.loads((out / "meta/info.json").read_text())["total_episodes"]
    except (OSError, ValueError):
        return 0


def wait_saved(out, n, timeout=15.0) -> bool:
    deadline = time.monotonic() + scaled(timeout)
    while time.monotonic() < deadline:
        if saved(out) >= n:
            return True
        time.sleep(0.1)
    return False


@pytest.fixture
def stack(tmp_path, port):
    r = robot(port, tmp_path / "robot.log")
    rec = StateRecorder(port)
    video = pattern_camera(port, tmp_path / "video.log")
    try:
        rec.wait_ready(r)
        yield port, rec
    finally:
        video.stop()
        rec.close()
        r.stop()


def test_two_driven_stretches_become_two_episodes_then_a_kill_loses_nothing_saved(stack, tmp_path):
    (port, states), out = stack, tmp_path / "dataset"
    rec = recorder(port, out, tmp_path / "record.log", "--episodes", "2", "--json", str(tmp_path / "r.json"))
    time.sleep(scaled(1.0))  # the recorder is up and listening
    drive(port, tmp_path, states, "a")
    assert wait_saved(out, 1), rec.output()
    drive(port, tmp_path, states, "b")
    assert rec.wait(timeout=20) == 0, rec.output()  # it stops by itself after 2 episodes

    info = json.loads((out / "meta/info.json").read_text())
    assert info["total_episodes"] == 2
    names = info["features"]["action"]["names"]
    arm = [i for i, n in enumerate(names) if "shoulder" in n or "elbow" in n or "wrist" in n]
    assert len(arm) == 14
    total = 0
    for ep, name in enumerate("ab"):
        data = pq.read_table(out / f"data/chunk-000/file-00{ep}.parquet").to_pydict()
        n = len(data["index"])
        assert n >= 5  # about 3 s of driving at 10 fps; fewer on a busy machine, never none (and action[-5:])
        assert data["index"][0] == total and data["episode_index"] == [ep] * n
        total += n
        action = np.array(data["action"])[:, arm]
        state = np.array(data["observation.state"])[:, :14]
        np.testing.assert_allclose(action[-5:], np.tile(pose(name), (5, 1)), atol=1e-6)  # what was sent
        assert np.abs(state[-1] - pose(name)).max() < 0.05  # what the arms did
        cap = cv2.VideoCapture(str(out / f"videos/observation.images.head/chunk-000/file-00{ep}.mp4"))
        frames = 0
        while cap.read()[0]:
            frames += 1
        assert frames == n
    assert info["total_frames"] == total

    # Killed in the middle of an episode: the two saved ones stay, and recording goes on after.
    rec = recorder(port, out, tmp_path / "record2.log")
    time.sleep(scaled(1.0))
    c = cockpit(port, tmp_path / "cockpit-c.log", "--input", "script", str(script(tmp_path, states.arm_pose(), "a", seconds=8)))
    time.sleep(4.0)
    rec.p.send_signal(signal.SIGKILL)
    rec.p.wait(scaled(5))
    c.stop()
    assert saved(out) == 2
    rec = recorder(port, out, tmp_path / "record3.log", "--episodes", "1")
    time.sleep(scaled(1.0))
    drive(port, tmp_path, states, "b")
    assert rec.wait(timeout=20) == 0, rec.output()
    info = json.loads((out / "meta/info.json").read_text())
    assert info["total_episodes"] == 3 and info["splits"] == {"train": "0:3"}
    assert pq.read_table(out / "data/chunk-000/file-002.parquet").to_pydict()["index"][0] == total


def test_a_recorder_that_never_sees_a_robot_says_so_and_fails(tmp_path):
    from tests.conftest import free_port

    rec = recorder(free_port(), tmp_path / "data", tmp_path / "record.log", "--duration", "3")
    try:
        assert rec.wait(timeout=60) == 1, rec.output()
        assert "no state from robot 'g1a' arrived" in rec.output()
    finally:
        rec.stop()


def test_no_demonstration_disappears_silently_and_a_late_camera_delays_the_episode(tmp_path, port):
    """The audit's case: the camera late to start. A stretch driven with no camera at all is
    reported as not recorded; one whose camera starts midway becomes an episode that starts
    with the camera; every skipped tick is counted by its reason."""
    out, report = tmp_path / "dataset", tmp_path / "r.json"
    r = robot(port, tmp_path / "robot.log")
    states = StateRecorder(port)
    video = None
    try:
        states.wait_ready(r)
        rec = recorder(port, out, tmp_path / "record.log", "--episodes", "1", "--json", str(report))
        time.sleep(scaled(1.0))
        drive(port, tmp_path, states, "a")  # no homie-video yet
        deadline = time.monotonic() + scaled(3.0)  # the stretch ends when the robot's hold reaches the recorder
        while "was NOT recorded" not in rec.output() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert "was NOT recorded: no camera frame yet" in rec.output() and saved(out) == 0, rec.output()
        c = cockpit(port, tmp_path / "cockpit-b.log", "--input", "script",
                    str(script(tmp_path, states.arm_pose(), "b", seconds=9)))
        assert states.wait_for(lambda s: s.mode == "teleop", timeout=20), c.output()
        driven_from = time.monotonic()
        time.sleep(3.0)  # driving, still no camera
        video = pattern_camera(port, tmp_path / "video.log")
        assert c.wait(timeout=40) == 0, c.output()
        driven_s = time.monotonic() - driven_from
        assert rec.wait(timeout=20) == 0, rec.output()
        stats = json.loads(report.read_text())
        assert stats["unrecorded_stretches"] == 1 and stats["saved_episodes"] == 1
        assert stats["skipped"]["no_image"] >= 20  # the first stretch, then 3 s of the second
        assert stats["skipped_stale"] == sum(stats["skipped"].values())
        n = len(pq.read_table(out / "data/chunk-000/file-000.parquet").to_pydict()["index"])
        assert 5 <= n < (driven_s - 2.5) * 10, (n, driven_s)  # from the camera's first frame, not the stretch's start
        assert "driving, but not recording: no camera frame yet" in rec.output()
    finally:
        if video is not None:
            video.stop()
        states.close()
        r.stop()


def test_an_operator_taking_over_from_a_policy_records_an_intervention(tmp_path, port):
    """DAgger's raw material: a policy (an autonomous source) drives, an operator takes the robot
    from it and drives; that episode is flagged `homie/intervention` 1, an ordinary one 0."""
    out, report = tmp_path / "dataset", tmp_path / "r.json"
    r = robot(port, tmp_path / "robot.log")
    states = StateRecorder(port)
    video = pattern_camera(port, tmp_path / "video.log")
    try:
        states.wait_ready(r)
        rec = recorder(port, out, tmp_path / "record.log", "--episodes", "2", "--json", str(report))
        time.sleep(scaled(1.0))
        drive(port, tmp_path, states, "a")  # an operator's own episode
        assert wait_saved(out, 1), rec.output()
        policy = cockpit(port, tmp_path / "policy.log", "--input", "script",
                         str(script(tmp_path, states.arm_pose(), "a", seconds=60)), "--auto", "--source-id", "41")
        assert states.wait_for(lambda s: s.lease_auto and s.mode == "auto", timeout=20), policy.output()
        t_auto = time.monotonic()
        time.sleep(scaled(1.0))
        followed = time.monotonic() - t_auto  # at least this long the robot followed the policy
        drive(port, tmp_path, states, "b")  # takes the robot from the policy, drives it to b
        assert rec.wait(timeout=20) == 0, rec.output()
        policy.stop()
        rows = [pq.read_table(p).to_pylist()[0] for p in sorted((out / "meta/episodes").glob("chunk-*/file-*.parquet"))]
        assert [row["homie/intervention"] for row in rows] == [0, 1], rows
        # the intervention carries the policy's clock at its first frame, taken after the takeover
        # (the recorder may see the policy begin a few of its 10 Hz ticks after this test did)
        assert rows[0]["homie/policy_clock_s"] == -1.0
        assert rows[1]["homie/policy_clock_s"] > followed - 0.5, rows[1]
        assert json.loads(report.read_text())["interventions"] == 1
        assert "an intervention (taken over from a policy)" in rec.output()
    finally:
        video.stop()
        states.close()
        r.stop()
