"""Gloves: the reading->angle curve, calibration from emulated poses, and retargeting tables."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from homie_cockpit.devices.boards.emulator import BoardEmulator, BoardSpec
from homie_cockpit.devices.boards.framing import TYPE_LEFT_GLOVE
from homie_cockpit.devices.gloves import calibration as cal
from homie_cockpit.devices.gloves.channels import CHANNEL_NAMES, CHANNELS, INDEX, N_CHANNELS, YAW_CHANNELS
from homie_cockpit.devices.gloves.curve import ChannelCurve, fit_kappa, fraction_from_t, t_from_fraction
from homie_cockpit.devices.gloves.gloves import Gloves, GlovesConfig
from homie_cockpit.devices.gloves.retarget import HandProfileError, bundled_hands, load_hand, parse_hand
from homie_cockpit.devices.gloves.sensor import GloveSensor
from tests.timing import scaled


# ---- channels and curve ----------------------------------------------------------------------
def test_channels_follow_the_papers_ranges():
    assert N_CHANNELS == 15 and CHANNEL_NAMES[:3] == ("thumb_tip", "thumb_pad", "thumb_yaw")
    thumb_pad = CHANNELS[INDEX["thumb_pad"]]
    assert (thumb_pad.range_deg, thumb_pad.span_counts) == (100, 1024)
    assert (CHANNELS[INDEX["pinky_yaw"]].range_deg, CHANNELS[INDEX["pinky_yaw"]].span_counts) == (45, 416)


@settings(max_examples=100, deadline=None)
@given(st.floats(-6, 6), st.floats(100, 3000), st.floats(-1500, 1500).filter(lambda d: abs(d) > 50))
def test_curve_is_monotone_spans_the_range_and_inverts(kappa, r_open, delta):
    c = ChannelCurve(r_open, r_open + delta, math.radians(90), kappa)
    r = np.linspace(r_open, r_open + delta, 200)
    a = c.angle(r)
    assert np.all(np.diff(a) >= -1e-12)
    assert a[0] == pytest.approx(0.0, abs=1e-9) and a[-1] == pytest.approx(math.radians(90))
    f = np.linspace(0, 1, 50)
    assert np.allclose(fraction_from_t(t_from_fraction(f, kappa), kappa), f, atol=1e-9)
    assert c.angle(r_open - delta) == 0.0 and c.angle(r_open + 2 * delta) == pytest.approx(math.radians(90))


def test_curve_is_not_linear_and_kappa_is_fitted_from_one_pose():
    assert fraction_from_t(0.5, 1.5) < 0.5 - 0.05  # the exponential law bends it
    kappa = 2.3
    t_mid = float(t_from_fraction(0.5, kappa))  # the reading seen with the finger at half its range
    assert fit_kappa(t_mid, 0.5) == pytest.approx(kappa, abs=1e-6)
    with pytest.raises(ValueError):
        fit_kappa(1.0, 0.5)


# ---- calibration ------------------------------------------------------------------------------
def pose_readings(sensor: GloveSensor, rng=None) -> dict[str, np.ndarray]:
    fist = np.ones(N_CHANNELS)
    fist[list(YAW_CHANNELS)] = 0.0
    spread = np.zeros(N_CHANNELS)
    spread[list(YAW_CHANNELS)] = 1.0
    return {"open": np.array(sensor.counts(np.zeros(N_CHANNELS), rng)), "fist": np.array(sensor.counts(fist, rng)),
            "spread": np.array(sensor.counts(spread, rng))}


def test_solve_recovers_each_channels_open_and_closed_readings():
    sensor = GloveSensor.default("left", seed=4)
    c = cal.solve("left", "g1", pose_readings(sensor))
    assert [ch.r_open for ch in c.channels] == list(sensor.r_open)
    assert [ch.r_close for ch in c.channels] == list(sensor.r_close)
    assert any(o > cl for o, cl in zip(sensor.r_open, sensor.r_close))  # some sensors read the other way round


def test_a_half_bent_pose_fits_each_channels_curve():
    import dataclasses

    sensor = dataclasses.replace(GloveSensor.default("left", seed=3), kappa=2.4, noise_counts=0.0)
    readings = pose_readings(sensor)
    half = np.full(N_CHANNELS, 0.5)
    half[list(YAW_CHANNELS)] = 0.0
    readings["half"] = np.array(sensor.counts(half))
    c = cal.solve("left", "k", readings)
    for i, ch in enumerate(c.channels):
        assert ch.kappa == pytest.approx(1.5 if i in YAW_CHANNELS else 2.4, abs=0.05), ch.name
    wrong = dict(readings, half=readings["open"].copy())  # "half" held with the hand open
    with pytest.raises(cal.GloveCalibrationError, match="half-bent pose"):
        cal.solve("left", "k", wrong)


def test_a_channel_that_did_not_move_is_refused_by_name():
    sensor = GloveSensor.default("right", seed=1)
    readings = pose_readings(sensor)
    readings["fist"][INDEX["ring_pad"]] = readings["open"][INDEX["ring_pad"]] + 20
    readings["spread"][INDEX["thumb_yaw"]] = readings["open"][INDEX["thumb_yaw"]]
    with pytest.raises(cal.GloveCalibrationError, match="ring_pad.*thumb_yaw|thumb_yaw.*ring_pad"):
        cal.solve("right", "g2", readings)


def test_calibration_file_round_trips_and_refuses_other_versions(tmp_path):
    c = cal.solve("left", "ABC/1", pose_readings(GloveSensor.default("left")))
    path = cal.save(c, cal.calibration_path("left", "ABC/1", tmp_path))
    assert path.name == "glove-left-ABC_1.json"
    assert cal.load(path) == c
    doc = json.loads(path.read_text())
    doc["version"] = 99
    path.write_text(json.dumps(doc))
    with pytest.raises(cal.GloveCalibrationError, match="version 99"):
        cal.load(path)
    with pytest.raises(cal.GloveCalibrationError, match="run `homie-cockpit calibrate gloves`"):
        cal.load(tmp_path / "none.json")


def test_wizard_calibrates_an_emulated_glove_on_a_pty_and_angles_come_out_right(tmp_path):
    """The wizard reads a real pty; each prompt moves the emulated hand to the pose asked for."""
    sensor = GloveSensor.default("left", seed=7)
    pose = {"fractions": np.zeros(N_CHANNELS)}
    rng = np.random.default_rng(0)
    emu = BoardEmulator([BoardSpec("left", TYPE_LEFT_GLOVE, 300.0, lambda t: sensor.counts(pose["fractions"], rng))]).start()
    targets = {"open": np.zeros(N_CHANNELS), "fist": np.where(np.isin(range(N_CHANNELS), YAW_CHANNELS), 0.0, 1.0),
               "spread": np.where(np.isin(range(N_CHANNELS), YAW_CHANNELS), 1.0, 0.0)}
    gloves = None
    try:
        from homie_cockpit.devices.boards.reader import BoardConfig, BoardReader

        reader = BoardReader(BoardConfig(emu.paths()["left"], "left glove", lengths=((TYPE_LEFT_GLOVE, 30),))).start()

        def sample():
            got = reader.latest(TYPE_LEFT_GLOVE)
            return None if got is None else (np.asarray(got[0].values, float), got[1])

        def wait(prompt: str) -> None:
            name = prompt.split("(")[1].split(")")[0]
            pose["fractions"] = targets[name]
            time.sleep(scaled(0.05))  # frames already in flight show the old pose; the capture starts after them

        try:
            c, path = cal.calibrate("left", "emu", sample, wait, directory=tmp_path)
        finally:
            reader.stop()
        assert path.exists()
        assert np.allclose([ch.r_open for ch in c.channels], sensor.r_open, atol=4)
        assert np.allclose([ch.r_close for ch in c.channels], sensor.r_close, atol=4)

        # With that calibration, a half-bent hand reads as half of each channel's paper range.
        gloves = Gloves(GlovesConfig(emu.paths()["left"], "/nonexistent"), c, c).start()
        pose["fractions"] = np.full(N_CHANNELS, 0.5)
        time.sleep(scaled(0.1))
        left = gloves.side("left")
        assert left is not None and left.valid
        expected = 0.5 * np.array([ch.range_rad for ch in CHANNELS])
        assert np.abs(left.angles - expected).max() < math.radians(2.0)
        assert not gloves.healthy()  # the right glove is missing, so hands are not valid
    finally:
        if gloves is not None:
            gloves.close()
        emu.stop()


# ---- retargeting ----------------------------------------------------------------------------------
def test_dex3_1_table_drives_exactly_the_g1_hand_joints_in_the_packets_order(g1):
    hand = load_hand("dex3_1")
    names = [g1.joint_names[i] for i in g1.hand_idx]
    order = hand.order_for(names)
    assert [hand.joints[i].name for i in order] == names
    lo, hi = g1.lower[g1.hand_idx], g1.upper[g1.hand_idx]
    opened = hand.targets(np.zeros(15), np.zeros(15))[order]
    closed = hand.targets(np.ones(15), np.ones(15))[order]
    assert np.allclose(opened, 0.0)
    assert np.all(closed >= lo - 1e-3) and np.all(closed <= hi + 1e-3)
    # Mirrored closing: left index/middle negative, right positive; thumb_2 the other way round.
    by_name = dict(zip(names, closed))
    assert by_name["left_hand_index_0_joint"] < 0 < by_name["right_hand_index_0_joint"]
    assert by_name["left_hand_middle_1_joint"] < 0 < by_name["right_hand_middle_1_joint"]
    assert by_name["left_hand_thumb_2_joint"] > 0 > by_name["right_hand_thumb_2_joint"]


def test_each_joint_follows_only_its_own_glove_and_channels():
    hand = load_hand("dex3_1")
    left = np.zeros(15)
    left[INDEX["index_pad"]] = 1.0
    q = dict(zip(hand.joint_names, hand.targets(left, np.zeros(15))))
    assert q["left_hand_index_0_joint"] == pytest.approx(-1.5708)
    assert all(v == 0 for k, v in q.items() if k != "left_hand_index_0_joint")


def test_inspire_table_six_per_hand_with_its_command_scale():
    hand = load_hand("inspire_rh56")
    assert len(hand.joints) == 12 and sum(j.side == "right" for j in hand.joints) == 6
    assert hand.joint_names[:6] == ("right_pinky_proximal_joint", "right_ring_proximal_joint",
                                    "right_middle_proximal_joint", "right_index_proximal_joint",
                                    "right_thumb_proximal_pitch_joint", "right_thumb_proximal_yaw_joint")
    assert list(hand.commands(np.zeros(15), np.zeros(15))) == [1000] * 12
    assert list(hand.commands(np.ones(15), np.ones(15))) == [0] * 12
    half = hand.targets(np.full(15, 0.5), np.full(15, 0.5))
    assert half[0] == pytest.approx(0.735) and half[4] == pytest.approx(0.3)
    assert set(bundled_hands()) >= {"dex3_1", "inspire_rh56"}


def test_a_new_hand_is_a_table_and_bad_tables_say_why(tmp_path):
    path = tmp_path / "claw.toml"
    path.write_text('name = "claw"\n[[joint]]\nname = "grip"\nside = "right"\nfrom = ["index_tip", "middle_tip"]\n'
                    "open = 0.1\nclosed = 0.9\n")
    right = np.zeros(15)
    right[INDEX["index_tip"]] = 1.0
    assert load_hand(str(path)).targets(np.zeros(15), right)[0] == pytest.approx(0.5)
    with pytest.raises(HandProfileError, match="index_knuckle"):
        parse_hand('[[joint]]\nname = "a"\nside = "left"\nfrom = ["index_knuckle"]\nopen = 0\nclosed = 1\n')
    with pytest.raises(HandProfileError, match="no hand profile named"):
        load_hand("shadow")
    with pytest.raises(HandProfileError, match="does not drive"):
        load_hand(str(path)).order_for(["left_hand_thumb_0_joint"])
