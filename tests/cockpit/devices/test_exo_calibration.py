"""Calibration: n and s recovered from emulated readings, stored per device, checked at start."""

from __future__ import annotations

import json
import math
import random

import numpy as np
import pytest

from homie_cockpit.devices.dynamixel import calibration as cal
from homie_cockpit.devices.dynamixel.angles import JOINT_NAMES, AngleMap
from homie_cockpit.devices.dynamixel.cli import main_calibrate_exo
from homie_cockpit.devices.dynamixel.emulator import EmulatorConfig
from homie_cockpit.devices.dynamixel.errors import CalibrationError, CalibrationMismatch
from homie_cockpit.devices.dynamixel.exo import ExoArms, ExoConfig
from homie_cockpit.devices.dynamixel.motion import HornModel, hold, through_horns

from tests.cockpit.devices.helpers import TEST_LATENCY_MS


def random_horns(seed: int) -> HornModel:
    rng = random.Random(seed)
    return HornModel(tuple(rng.randrange(4) for _ in range(14)), tuple(rng.choice((1, -1)) for _ in range(14)))


def sloppy(q, seed: int, max_off_deg: float = 12.0) -> list[float]:
    """An operator's version of a pose: each joint a little off."""
    rng = random.Random(seed)
    return [v + math.radians(rng.uniform(-max_off_deg, max_off_deg)) for v in q]


def test_the_two_poses_move_every_joint_within_its_limits(g1):
    lo, hi = g1.lower[g1.arm_idx], g1.upper[g1.arm_idx]
    for pose in cal.DEFAULT_POSES:
        assert len(pose.q) == 14 and np.all(np.array(pose.q) >= lo) and np.all(np.array(pose.q) <= hi), pose.name
    moved = np.abs(np.subtract(cal.POSE_REACH.q, cal.POSE_ZERO.q))
    assert np.all(moved >= math.radians(40))


@pytest.mark.parametrize("seed", range(20))
def test_solve_recovers_random_horn_offsets_and_signs(seed):
    horns = random_horns(seed)
    p1, p2 = cal.POSE_ZERO.q, cal.POSE_REACH.q
    c1, c2 = horns.counts(sloppy(p1, seed)), horns.counts(sloppy(p2, seed + 100))
    joints = cal.solve(p1, c1, p2, c2)
    assert [j.n for j in joints] == list(horns.n)
    assert [j.s for j in joints] == list(horns.s)


def test_solve_names_a_joint_that_did_not_move():
    horns = random_horns(1)
    c1 = horns.counts(cal.POSE_ZERO.q)
    q2 = list(cal.POSE_REACH.q)
    q2[10] = cal.POSE_ZERO.q[10]  # right elbow left where it was
    with pytest.raises(CalibrationError, match=r"right_elbow_joint moved 0°, expected 45°"):
        cal.solve(cal.POSE_ZERO.q, c1, cal.POSE_REACH.q, horns.counts(q2))


@pytest.fixture
def posed_exo(make_emulator):
    """An emulated exoskeleton with random horns, and a function that makes the 'operator' hold a pose."""
    horns = random_horns(42)
    emu = make_emulator(EmulatorConfig.chain(14), through_horns(hold(cal.POSE_ZERO.q), horns))
    state = {"horns": horns, "n": 0}

    def hold_pose(q, horns=None):
        state["n"] += 1
        if horns is not None:
            state["horns"] = horns
        emu.set_motion(through_horns(hold(sloppy(q, state["n"])), state["horns"]))

    return emu, horns, hold_pose


def test_calibrate_store_and_start_gate(posed_exo, tmp_path):
    emu, horns, hold_pose = posed_exo
    prompts = []

    def operator(prompt: str) -> None:
        prompts.append(prompt)
        hold_pose(cal.POSE_ZERO.q if prompt.startswith("hold pose 1") else cal.POSE_REACH.q)

    config = ExoConfig.one_bus(emu.path, latency_timer_ms=TEST_LATENCY_MS, serial="emu-exo-1")
    with ExoArms(config) as arms:
        result, path = cal.calibrate_exo(arms, wait=operator, directory=tmp_path)
    assert [p.split(" (")[0] for p in prompts] == ["hold pose 1", "hold pose 2"]
    assert [j.n for j in result.joints] == list(horns.n) and [j.s for j in result.joints] == list(horns.s)

    # a versioned file per device, keyed by its serial
    assert path == tmp_path / "exo-emu-exo-1.json"
    stored = json.loads(path.read_text())
    assert stored["format"] == "homie-exo-calibration" and stored["version"] == 1 and stored["serial"] == "emu-exo-1"
    assert [j["name"] for j in stored["joints"]] == list(JOINT_NAMES)

    # next start: the operator holds pose 1, the calibration loads by serial, angles come out right
    hold_pose(cal.POSE_ZERO.q)
    loaded = cal.load_for(ExoArms(config), tmp_path)
    assert loaded == result
    with ExoArms(config, loaded.angle_map()) as arms:
        q = arms.wait_valid().q
        assert np.all(np.abs(q - np.array(cal.POSE_ZERO.q)) < math.radians(13))

    # after a power cycle one horn reads a quarter turn away: refuse to engage, naming that joint
    wrapped = HornModel(tuple(n + (1 if i == 3 else 0) for i, n in enumerate(horns.n)), horns.s)
    hold_pose(cal.POSE_ZERO.q, wrapped)
    with pytest.raises(CalibrationMismatch, match="left_elbow_joint") as e:
        ExoArms(config, loaded.angle_map()).start()
    assert e.value.joints == ["left_elbow_joint"] and "refusing to engage" in str(e.value)

    # a whole turn away is refused too, and said to be one
    turned = HornModel(tuple(n + (4 if i == 12 else 0) for i, n in enumerate(horns.n)), horns.s)
    hold_pose(cal.POSE_ZERO.q, turned)
    with pytest.raises(CalibrationMismatch, match="right_wrist_pitch_joint.*full turn") as e:
        ExoArms(config, loaded.angle_map()).start()
    assert e.value.joints == ["right_wrist_pitch_joint"]


def test_operator_not_in_the_start_pose_is_refused(posed_exo):
    emu, horns, hold_pose = posed_exo
    angles = AngleMap(horns.n, horns.s, (0.0,) * 14, cal.POSE_ZERO.q)
    q = list(cal.POSE_ZERO.q)
    q[7] = -1.2  # right shoulder pitch well forward
    hold_pose(q)
    with pytest.raises(CalibrationMismatch, match="right_shoulder_pitch_joint"):
        ExoArms(ExoConfig.one_bus(emu.path, latency_timer_ms=TEST_LATENCY_MS), angles).start()


def test_capture_refuses_a_moving_operator(make_emulator):
    emu = make_emulator(EmulatorConfig.chain(14), lambda t: [int(t * 20000)] * 14)
    with ExoArms(ExoConfig.one_bus(emu.path, latency_timer_ms=TEST_LATENCY_MS)) as arms:
        with pytest.raises(CalibrationError, match="hold still"):
            cal.capture(arms, samples=25)


def test_stored_file_versions_are_checked(tmp_path):
    good = cal.ExoCalibration("x", tuple(cal.JointCalibration(n, 0, 1) for n in JOINT_NAMES), (0.0,) * 14)
    path = cal.save(good, tmp_path / "exo-x.json")
    assert cal.load(path) == good
    data = json.loads(path.read_text())
    data["version"] = 99
    path.write_text(json.dumps(data))
    with pytest.raises(CalibrationError, match="version 99"):
        cal.load(path)
    with pytest.raises(CalibrationError, match="run the calibration first"):
        cal.load(tmp_path / "missing.json")


def test_default_folder_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))
    assert cal.calibration_path("FT1ABC/0") == tmp_path / "homie" / "calibration" / "exo-FT1ABC_0.json"


def test_interactive_wrapper_runs_without_a_terminal(posed_exo, tmp_path, capsys):
    emu, _horns, hold_pose = posed_exo

    def fake_input(prompt: str) -> str:
        hold_pose(cal.POSE_ZERO.q if prompt.startswith("hold pose 1") else cal.POSE_REACH.q)
        return ""

    rc = main_calibrate_exo(["--port", emu.path, "--serial", "pty-1", "--dir", str(tmp_path),
                             "--latency-ms", str(TEST_LATENCY_MS)], prompt=fake_input)
    assert rc == 0
    out = capsys.readouterr().out
    assert f"saved {tmp_path / 'exo-pty-1.json'}" in out and "left_shoulder_pitch_joint" in out
