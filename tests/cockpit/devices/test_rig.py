"""The rig: every device emulated in its own process, one input, a VALID bit per healthy device."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest
import serial

from homie_cockpit.devices.boards.framing import TYPE_PEDALS, FrameDecoder
from homie_cockpit.devices.rig import build, motion
from homie_cockpit.devices.rig.emulated import EmulatedRig, EmulatedRigConfig
from tests import reaper
from tests.timing import scaled

HOLD = """\
0 left_arm=0.1,0.2,0.3,0.4,0.5,0.6,0.7 right_arm=-0.1,-0.2,-0.3,0.4,-0.5,0.6,-0.7 left_glove=1 right_glove=0.5 pedals=0,0,0.5
"""


def wait_for(read, cond, timeout: float = 5.0):
    timeout = scaled(timeout)
    end = time.monotonic() + timeout
    last = None
    while time.monotonic() < end:
        last = read()
        if cond(last):
            return last
        time.sleep(0.01)
    raise AssertionError(f"condition not met in {timeout:.1f} s; last: {last}")


# ---- the motion script ----------------------------------------------------------------------------
def test_motion_script_interpolates_holds_steps_buttons_and_loops():
    s = motion.parse("0 left_arm=0,0,0,0,0,0,0 buttons=0,0 left_glove=0\n2 left_arm=1,0,0,0,0,0,0.5 buttons=1,0\n"
                     "3 left_glove=1\n4\nloop\n")
    assert s.arms(1.0)[:7] == pytest.approx([0.5, 0, 0, 0, 0, 0, 0.25]) and s.arms(1.0)[7:] == [0.0] * 7
    assert list(s.buttons(1.9)) == [0, 0] and list(s.buttons(2.0)) == [1, 0]
    assert s.glove("left", 1.5) == pytest.approx(np.full(15, 0.5)) and s.glove("right", 3) == pytest.approx(np.zeros(15))
    assert s.arms(5.0)[0] == pytest.approx(0.5)  # looped: 5 s is 1 s
    assert motion.parse(motion.DEMO).arms(0.0) == [0.0] * 14  # the demo starts where the robot's engage gate allows


@pytest.mark.parametrize("text, message", [
    ("0 left_arm=1,2\n", "needs 7 values"), ("1 pedals=0,0,0\n0.5\n", "backwards"),
    ("0 elbow=1\n", "unknown field"), ("soon pedals=0,0,0\n", "time in seconds"),
])
def test_motion_script_errors_name_the_line(text, message):
    with pytest.raises(motion.MotionScriptError, match=message):
        motion.parse(text, "s.txt")


# ---- the rig input ---------------------------------------------------------------------------------
@pytest.fixture
def rig_input(g1, tmp_path):
    rig = EmulatedRig(motion.parse(HOLD), EmulatedRigConfig(link_dir=str(tmp_path / "dev"))).start()
    inp = build.from_emulated(rig, g1)
    inp.start()
    yield rig, inp
    inp.close()


def test_every_group_is_valid_and_carries_the_emulated_pose(rig_input, g1):
    _, inp = rig_input
    f = wait_for(lambda: inp.read(0.0), lambda f: f.arms is not None and f.hands is not None and f.loco is not None)
    assert np.abs(f.arms - np.array(motion.parse(HOLD).arms(0))).max() < 0.003  # one servo count is 0.0015 rad
    names = [g1.joint_names[i] for i in g1.hand_idx]
    hands = dict(zip(names, f.hands))
    assert hands["left_hand_index_1_joint"] == pytest.approx(-1.7453, abs=0.03)  # left fist
    assert hands["right_hand_index_1_joint"] == pytest.approx(0.5 * 1.7453, abs=0.03)  # right half closed
    assert f.loco[0] == pytest.approx(g1.loco.vx[1] * (0.5 - 0.04) / 0.93, abs=0.02) and f.loco[3] == pytest.approx(0.74)
    assert np.all(f.hands >= g1.lower[g1.hand_idx] - 1e-6) and np.all(f.hands <= g1.upper[g1.hand_idx] + 1e-6)


def test_boards_unplugged_clear_hands_and_loco_only_and_come_back(rig_input):
    rig, inp = rig_input
    wait_for(lambda: inp.read(0.0), lambda f: f.hands is not None and f.loco is not None)
    rig.stop_boards()
    f = wait_for(lambda: inp.read(0.0), lambda f: f.hands is None and f.loco is None)
    assert f.arms is not None  # the exoskeleton still drives the arms
    # The groups drop as soon as the boards go stale (0.1 s); "lost" follows when the read fails.
    st = wait_for(inp.status, lambda st: st["glove_left"]["state"] == "lost")
    assert not st["pedals"]["healthy"]
    rig.start_boards()  # plugged back in: the readers reopen the same stable names
    wait_for(lambda: inp.read(0.0), lambda f: f.hands is not None and f.loco is not None)
    assert inp.status()["pedals"]["opens"] >= 2


def test_exoskeleton_lost_clears_the_arms_only(rig_input):
    rig, inp = rig_input
    wait_for(lambda: inp.read(0.0), lambda f: f.arms is not None)
    rig.exo.stop()
    f = wait_for(lambda: inp.read(0.0), lambda f: f.arms is None)
    assert f.hands is not None and f.loco is not None


# ---- the command line ---------------------------------------------------------------------------------
def test_emulate_prints_the_ptys_that_speak_the_frames_and_writes_a_rig(tmp_path, g1):
    rig_file = tmp_path / "rig.toml"
    p = reaper.spawn([sys.executable, "-m", "homie_cockpit.cli", "emulate", "--write-rig", str(rig_file)],
                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        paths = json.loads(p.stdout.readline())
        assert set(paths) == {"exo", "glove_left", "glove_right", "pedals"}
        with serial.Serial(paths["pedals"], 921600, timeout=0.2) as port:
            d = FrameDecoder({TYPE_PEDALS: 10})
            frames = []
            while len(frames) < 20:
                frames += d.feed(port.read(64))
        assert all(f.type == TYPE_PEDALS and len(f.values) == 5 for f in frames)
        out = subprocess.run([sys.executable, "-m", "homie_cockpit.cli", "devices", "--rig", str(rig_file), "--json",
                              "--duration", "1.2", "--every", "0.6"], capture_output=True, text=True, timeout=scaled(60),
                             check=False)
        assert out.returncode == 0, out.stderr
        last = json.loads(out.stdout.strip().splitlines()[-1])
        for name in ("exo", "glove_left", "glove_right", "pedals"):
            assert last[name]["healthy"], (name, last[name])
        # Frames flow from every board; how many per second: bench/bench_devices.py.
        assert last["pedals"]["rate_hz"] > 0 and last["glove_left"]["decoder"]["frames"] > 0
        assert last["exo"]["reading"]["deg"] and len(last["glove_right"]["reading"]["counts"]) == 15
    finally:
        reaper.stop([p])
