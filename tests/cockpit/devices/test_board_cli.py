"""`homie-cockpit calibrate gloves|pedals` and `read gloves|pedals` against emulated boards on ptys."""

from __future__ import annotations

import json
import time

import numpy as np

from homie_cockpit.cli import main as cockpit_main
from homie_cockpit.devices.boards.emulator import BoardEmulator, BoardSpec
from homie_cockpit.devices.boards.framing import TYPE_LEFT_GLOVE, TYPE_PEDALS, TYPE_RIGHT_GLOVE
from homie_cockpit.devices.gloves import calibration as gcal
from homie_cockpit.devices.gloves.channels import N_CHANNELS, YAW_CHANNELS
from homie_cockpit.devices.gloves.sensor import GloveSensor
from homie_cockpit.devices.pedals import calibration as pcal
from homie_cockpit.devices.pedals.sensor import PedalSensor
from homie_cockpit.devices.rig import cli as rig_cli
from tests.timing import scaled

YAW = np.isin(np.arange(N_CHANNELS), YAW_CHANNELS)
HAND_POSES = {"open": np.zeros(N_CHANNELS), "fist": np.where(YAW, 0.0, 1.0), "spread": np.where(YAW, 1.0, 0.0),
              "half": np.where(YAW, 0.0, 0.5)}


def test_calibrate_gloves_walks_both_hands_through_the_poses(tmp_path, capsys):
    sensors = {side: GloveSensor.default(side, seed=5) for side in ("left", "right")}
    pose = {"left": HAND_POSES["open"], "right": HAND_POSES["open"]}
    emu = BoardEmulator([
        BoardSpec("left", TYPE_LEFT_GLOVE, 300.0, lambda t: sensors["left"].counts(pose["left"])),
        BoardSpec("right", TYPE_RIGHT_GLOVE, 300.0, lambda t: sensors["right"].counts(pose["right"])),
    ]).start()
    prompts = []

    def operator(message: str) -> str:
        prompts.append(message)
        side = message.split()[0]
        pose[side] = HAND_POSES[message.split("(")[1].split(")")[0]]
        time.sleep(scaled(0.05))  # frames in flight still show the old pose
        return ""

    try:
        paths = emu.paths()
        rc = rig_cli.main_calibrate_gloves(["--left", paths["left"], "--right", paths["right"], "--left-serial", "L1",
                                            "--right-serial", "R1", "--dir", str(tmp_path), "--fit-curve"], prompt=operator)
    finally:
        emu.stop()
    assert rc == 0, capsys.readouterr().err
    assert len(prompts) == 8 and "fist" in prompts[1] and "half" in prompts[7]
    for side, key in (("left", "L1"), ("right", "R1")):
        c = gcal.load(tmp_path / f"glove-{side}-{key}.json")
        assert c.side == side
        assert np.allclose([ch.r_close for ch in c.channels], sensors[side].r_close, atol=1)
        fitted = [ch.kappa for i, ch in enumerate(c.channels) if i not in YAW_CHANNELS]
        assert np.allclose(fitted, sensors[side].kappa, atol=0.1)  # the emulated sensors' own law
    assert "saved" in capsys.readouterr().out


def test_calibrate_gloves_refuses_a_dead_sensor_by_name(tmp_path, capsys):
    sensor = GloveSensor.default("left", seed=2)
    pose = {"f": HAND_POSES["open"]}

    def counts(t):
        c = sensor.counts(pose["f"])
        c[4] = 2000  # index_pad stuck
        return c

    emu = BoardEmulator([BoardSpec("left", TYPE_LEFT_GLOVE, 300.0, counts)]).start()

    def operator(message: str) -> str:
        pose["f"] = HAND_POSES[message.split("(")[1].split(")")[0]]
        time.sleep(scaled(0.05))  # frames in flight still show the old pose
        return ""

    try:
        rc = rig_cli.main_calibrate_gloves(["--left", emu.paths()["left"], "--left-serial", "L", "--dir", str(tmp_path)],
                                           prompt=operator)
    finally:
        emu.stop()
    assert rc == 1 and "index_pad" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_calibrate_pedals_then_read_them(tmp_path, capsys):
    sensor = PedalSensor(pcal.PedalCalibration((1600.0, 1700.0, 1800.0), (2200.0, 2310.0, 2390.0)))
    press = {"x": [0.0, 0.0, 0.0]}
    emu = BoardEmulator([BoardSpec("pedals", TYPE_PEDALS, 500.0, lambda t: sensor.values(press["x"], (0, 1)))]).start()

    def operator(message: str) -> str:
        press["x"] = [1.0, 1.0, 1.0] if "full" in message else [0.0, 0.0, 0.0]
        time.sleep(scaled(0.05))  # frames in flight still show the old pose
        return ""

    try:
        path = emu.paths()["pedals"]
        rc = rig_cli.main_calibrate_pedals(["--port", path, "--serial", "P", "--dir", str(tmp_path)], prompt=operator)
        assert rc == 0, capsys.readouterr().err
        c = pcal.load(tmp_path / "pedals-P.json")
        assert np.allclose(c.rest, sensor.calibration.rest, atol=3) and np.allclose(c.full, sensor.calibration.full, atol=3)
        capsys.readouterr()
        assert cockpit_main(["read", "pedals", "--port", path, "--duration", "0.5"]) == 0
        out = capsys.readouterr().out.strip().splitlines()
        assert out and "ok" in out[-1] and out[-1].split()[-1] == "1"  # the direction button, held
    finally:
        emu.stop()


def test_device_commands_name_the_devices(capsys):
    assert cockpit_main(["calibrate", "feet"]) == 2
    assert "exo, gloves, pedals" in capsys.readouterr().err
    assert cockpit_main(["setup", "gloves"]) == 2
    assert "choose a device: exo" in capsys.readouterr().err


def test_devices_json_reports_every_emulated_device(capsys):
    assert rig_cli.main_devices(["--emulate", "--json", "--duration", "0"]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {"exo", "glove_left", "glove_right", "pedals"} <= set(report)
    assert report["pedals"]["decoder"]["dropped"] == {"crc": 0, "length": 0}


def test_devices_json_counts_corruption_while_the_boards_stay_healthy(capsys):
    assert rig_cli.main_devices(["--emulate", "--flip-every", "20", "--garbage-every", "30", "--json",
                                 "--duration", "1", "--every", "1"]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for board in ("glove_left", "glove_right", "pedals"):
        d = report[board]
        assert d["healthy"] and d["decoder"]["lost"] > 0 and d["decoder"]["garbage_bytes"] > 0, (board, d)


def test_open_only_corrects_a_drifted_glove_and_keeps_its_spans(tmp_path, capsys):
    import dataclasses

    sensor = GloveSensor.default("left", seed=8)
    stored = gcal.solve("left", "L", {k: np.array(sensor.counts(v)) for k, v in HAND_POSES.items() if k != "half"})
    gcal.save(stored, gcal.calibration_path("left", "L", tmp_path))
    drifted = dataclasses.replace(sensor, r_open=tuple(o + 37 for o in sensor.r_open),
                                  r_close=tuple(c + 37 for c in sensor.r_close))
    emu = BoardEmulator([BoardSpec("left", TYPE_LEFT_GLOVE, 300.0, lambda t: drifted.counts(np.zeros(N_CHANNELS)))]).start()
    try:
        rc = rig_cli.main_calibrate_gloves(["--left", emu.paths()["left"], "--left-serial", "L", "--dir", str(tmp_path),
                                            "--open-only"], prompt=lambda m: "")
    finally:
        emu.stop()
    assert rc == 0, capsys.readouterr().err
    c = gcal.load(tmp_path / "glove-left-L.json")
    assert np.allclose([ch.r_open for ch in c.channels], drifted.r_open, atol=1)
    assert np.allclose([ch.r_close for ch in c.channels], drifted.r_close, atol=1)
