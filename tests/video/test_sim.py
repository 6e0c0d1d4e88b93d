"""The simulator's head camera: placement, rendering from the robot's published state, e2e."""

from __future__ import annotations

import json
import logging
import signal
import time

import numpy as np
import pytest

from homie_common.keys import RobotKeys
from homie_sim.scene import get_scene
from homie_common.state import SimWorld, pack_sim_state
from homie_robot.backends.shared_world import SharedWorld
from homie_common.video import VideoReceiver
from homie_video.sources import sim
from homie_sim.render import CAMERA_NAME, SimRenderer, build_model
from homie_video.sources.sim import SimCameraSource
from tests.conftest import free_port
from tests.e2e.procs import StateRecorder, cockpit, robot
from tests.timing import scaled
from tests.video.helpers import listening_session, video, wait_until

W, H = 320, 240
DOWN = np.zeros(7)
REACH_L = np.array([-0.8, 0.2, 0, 0.6, 0, 0, 0])
REACH_R = np.array([-0.8, -0.2, 0, 0.6, 0, 0, 0])


def fmt(a) -> str:
    return ",".join(f"{x:g}" for x in a)


@pytest.fixture(scope="module")
def model(g1):
    return build_model(g1, W, H)


def standing_qpos(model, profile, left=DOWN, right=DOWN) -> np.ndarray:
    q = model.qpos0.copy()
    q[2] = profile.standing_pelvis_height
    pose = np.array(profile.default_pose, dtype=float)
    names = profile.joint_names
    for side, arm in (("left", left), ("right", right)):
        idx = [i for i, j in enumerate(profile.joints) if j.group == "arm" and j.name.startswith(f"{side}_")]
        pose[idx] = arm
    for name, value in zip(names, pose):
        q[model.jnt_qposadr[model.joint(name).id]] = value
    return q


def lower_half_diff(a: np.ndarray, b: np.ndarray) -> float:
    h = a.shape[0] // 2
    return float(np.abs(a[h:].astype(np.int16) - b[h:]).mean())


def test_camera_sits_on_the_torso(model):
    cam = model.camera(CAMERA_NAME)
    assert model.body(int(cam.bodyid[0])).name == "torso_link"
    assert model.vis.global_.offwidth >= W and model.vis.quality.shadowsize == 0


def test_both_hands_in_view_arms_down_and_reaching(model, g1):
    """Segmentation: pixels whose geom belongs to each hand (wrist and Dex3-1 links)."""
    rend = SimRenderer(model, W, H)
    try:
        for left, right in ((DOWN, DOWN), (REACH_L, REACH_R)):
            geoms = np.unique(rend.segment(standing_qpos(model, g1, left, right)))
            bodies = {model.body(int(model.geom_bodyid[g])).name for g in geoms if g >= 0}
            for side in ("left", "right"):
                hand = {b for b in bodies if b.startswith((f"{side}_hand", f"{side}_wrist"))}
                assert hand, f"{side} hand not in view with arms {fmt(left)}: sees {sorted(bodies)}"
    finally:
        rend.close()


def test_render_changes_with_the_arms_and_not_without(model, g1):
    rend = SimRenderer(model, W, H)
    try:
        down = rend.render(standing_qpos(model, g1))
        again = rend.render(standing_qpos(model, g1))
        reach = rend.render(standing_qpos(model, g1, REACH_L, REACH_R))
    finally:
        rend.close()
    assert down.shape == (H, W, 3) and down.dtype == np.uint8
    assert lower_half_diff(down, again) == 0.0
    assert lower_half_diff(down, reach) > 10.0


def next_frame(src: SimCameraSource, timeout: float = 5.0):
    end = time.monotonic() + scaled(timeout)
    while time.monotonic() < end:
        if (f := src.read()) is not None:
            return f
        time.sleep(0.01)
    return None


def test_source_renders_only_new_states(port, model, g1, monkeypatch, caplog):
    monkeypatch.setattr(sim, "SILENCE_S", 0.2)
    session = listening_session(port)
    src = SimCameraSource(session, "g1a", W, H)
    pub = session.declare_publisher(RobotKeys("g1a").sim_state)
    try:
        src.open()
        assert src.read() is None  # no state yet: no frame, not a made-up one
        time.sleep(0.3)
        with caplog.at_level(logging.INFO, logger="homie.video"):
            assert src.read() is None and src.read() is None
        assert sum("no usable sim state" in r.getMessage() for r in caplog.records) == 1
        t_state = time.time_ns()
        pub.put(pack_sim_state(t_state, 1.0, standing_qpos(model, g1)))
        with caplog.at_level(logging.INFO, logger="homie.video"):
            f = next_frame(src)
        assert any("is back" in r.getMessage() for r in caplog.records)
        assert f is not None and f.t_source_ns == t_state and f.t_capture_ns >= t_state
        assert f.image.shape == (H, W, 3)
        assert src.read() is None  # nothing new since: no stale repeat
        pub.put(pack_sim_state(time.time_ns(), 1.0, np.zeros(5)))  # another model's qpos
        assert wait_until(lambda: src.read() is None and src.bad_states == 1, 5.0)
        pub.put(b"\x00garbage")
        assert wait_until(lambda: src.read() is None and src.bad_states == 2, 5.0)
    finally:
        pub.undeclare()
        src.close()
        session.close()


@pytest.mark.e2e
def test_sim_camera_sees_the_hands_move(tmp_path, g1):
    """homie-robot --sim, driven by a cockpit script, seen through homie-video --source sim."""
    robot_port, my_port = free_port(), free_port()
    arm_idx = g1.arm_idx
    reach = np.concatenate([REACH_L, REACH_R])
    rob = robot(robot_port, tmp_path / "robot.log", "--policy", "none")  # in the harness: still frames stay still
    states = StateRecorder(robot_port)
    session = listening_session(my_port)
    rx = None
    vid = cp = None
    try:
        states.wait_ready(rob)
        rx = VideoReceiver(session, "g1a", "head")
        vid = video(tmp_path / "video.log", "--source", "sim", "--size", f"{W}x{H}", "--fps", "10",
                    "--json", str(tmp_path / "video.json"), connect=[robot_port, my_port])

        def frame_after(t_ns: int, timeout: float = 20.0):
            end = time.monotonic() + scaled(timeout)
            f = rx.latest()
            while time.monotonic() < end:
                if f is not None and f.t_capture_ns > t_ns:
                    return f
                f = rx.wait_frame(0.5, newer_than=f) or f
            raise AssertionError(f"no frame after t={t_ns}:\n{vid.output()}")

        down1 = frame_after(time.time_ns(), 40.0)
        down2 = frame_after(down1.t_capture_ns)
        script = tmp_path / "reach.txt"
        script.write_text(
            f"0 left_arm={fmt(DOWN)} right_arm={fmt(DOWN)}\n2 left_arm={fmt(REACH_L)} right_arm={fmt(REACH_R)}\n7\n"
        )
        cp = cockpit(robot_port, tmp_path / "cockpit.log", "--input", "script", str(script))
        settled = states.wait_for(
            lambda s: np.abs(s.q[arm_idx] - reach).max() < 0.05 and np.abs(s.dq[arm_idx]).max() < 0.02, timeout=20.0
        )
        assert settled is not None, f"arms never reached the pose:\n{cp.output()}\n{rob.output()}"
        time.sleep(1.0)  # the torso (and the camera on it) sways a little more after the arms stop
        reach1 = frame_after(time.time_ns())
        reach2 = frame_after(reach1.t_capture_ns)
        vid.terminate_and_time(signal.SIGTERM)  # stop time: bench/bench_reaction.py
        assert cp.wait(timeout=20) == 0, cp.output()
    finally:
        for p in (cp, vid):
            if p is not None:
                p.stop()
        if rx is not None:
            rx.close()
        session.close()
        states.close()
        rob.stop()
    assert vid.p.returncode == 0, vid.log_path.read_text()
    assert rx.corrupt == 0
    moved = lower_half_diff(down1.image, reach1.image)
    still_down, still_reach = lower_half_diff(down1.image, down2.image), lower_half_diff(reach1.image, reach2.image)
    assert moved > 10.0, f"arms moved but the image barely changed: {moved:.1f}"
    assert still_down < 2.0 and still_reach < 2.0, f"same pose, different images: {still_down:.2f}, {still_reach:.2f}"
    print(f"lower-half mean abs difference: moved {moved:.1f}, same pose {still_down:.2f} / {still_reach:.2f}")
    stats = json.loads((tmp_path / "video.json").read_text())
    assert stats["published"] > 0 and stats["source"] == "sim"


HANDOVER_WORLD = SimWorld("handover", ("g1a", "g1b"))


def bodies_in_view(model, qpos) -> set[str]:
    rend = SimRenderer(model, W, H)
    try:
        geoms = np.unique(rend.segment(qpos))
    finally:
        rend.close()
    return {model.body(int(model.geom_bodyid[g])).name for g in geoms if g >= 0}


@pytest.mark.parametrize("me, other", [("g1a", "g1b"), ("g1b", "g1a")])
def test_in_a_shared_world_the_camera_rides_its_robot_and_sees_the_other(g1, me, other):
    world = SharedWorld(g1, get_scene("handover"), list(HANDOVER_WORLD.robots))
    model = build_model(g1, W, H, world=HANDOVER_WORLD, robot=me)
    try:
        assert model.nq == world.model.nq
        assert model.body(int(model.camera(CAMERA_NAME).bodyid[0])).name == f"{me}/torso_link"
        seen = bodies_in_view(model, world.qpos())
    finally:
        world.close()
    assert any(b.startswith(f"{other}/") for b in seen), f"{me} does not see {other}: {sorted(seen)}"
    assert any(b.startswith(f"{me}/{side}_hand") for side in ("left", "right") for b in seen)
    if me == "g1a":  # the apple lies at g1a's right hand
        assert "apple" in seen


def test_source_follows_the_world_the_robot_announces(port, g1):
    session = listening_session(port)
    src = SimCameraSource(session, "g1b", W, H)
    stranger = SimCameraSource(session, "g1c", W, H)
    pub = session.declare_publisher(RobotKeys("g1b").sim_state)
    pub_c = session.declare_publisher(RobotKeys("g1c").sim_state)
    world = SharedWorld(g1, get_scene("handover"), list(HANDOVER_WORLD.robots))
    try:
        src.open()
        stranger.open()
        pub.put(pack_sim_state(time.time_ns(), 0.0, world.qpos(), HANDOVER_WORLD))
        f = next_frame(src)
        assert f is not None and src.bad_states == 0  # rebuilt for the world instead of refusing its qpos
        pub_c.put(pack_sim_state(time.time_ns(), 0.0, world.qpos(), HANDOVER_WORLD))
        assert wait_until(lambda: stranger.read() is None and stranger.bad_states == 1, 5.0)  # g1c is not in it
    finally:
        world.close()
        pub.undeclare()
        pub_c.undeclare()
        src.close()
        stranger.close()
        session.close()
