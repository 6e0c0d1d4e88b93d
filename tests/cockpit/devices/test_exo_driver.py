"""ExoArms against emulated chains: angles, joint order, and every failure it must name."""

from __future__ import annotations

import random
import time

import numpy as np
import pytest

from homie_cockpit.devices.dynamixel import control_table as ct
from homie_cockpit.devices.dynamixel.angles import JOINT_NAMES, RAD_PER_COUNT, AngleMap
from homie_cockpit.devices.dynamixel.emulator import EmulatorConfig
from homie_cockpit.devices.dynamixel.errors import BusLost, ServoSilent, WrongBaud
from homie_cockpit.devices.dynamixel.exo import ExoArms, ExoConfig
from homie_cockpit.devices.dynamixel.motion import HornModel, fixed_counts, through_horns, wave
from homie_cockpit.devices.dynamixel.servo_setup import SetupConfig, setup
from homie_cockpit.devices.dynamixel.wire import WireConfig

from tests.cockpit.devices.helpers import TEST_LATENCY_MS
from tests.timing import scaled


def one_bus(path: str, **kw) -> ExoConfig:
    kw.setdefault("latency_timer_ms", TEST_LATENCY_MS)
    kw.setdefault("start_timeout_s", scaled(5.0))
    return ExoConfig.one_bus(path, **kw)


def wait_until(pred, timeout: float = 5.0, step: float = 0.01):
    end = time.monotonic() + scaled(timeout)
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(step)
    return pred()


def test_joint_names_are_the_g1_profile_arm_joints(g1):
    assert JOINT_NAMES == tuple(g1.joint_names[i] for i in g1.arm_idx)


@pytest.mark.parametrize("method", ["sync", "fast"])
def test_angles_match_the_motion_within_one_count(make_emulator, method):
    rng = random.Random(3)
    horns = HornModel(tuple(rng.randrange(4) for _ in range(14)), tuple(rng.choice((1, -1)) for _ in range(14)))
    joints = wave(period_s=4.0)
    emu = make_emulator(EmulatorConfig.chain(14), through_horns(joints, horns))
    angles = AngleMap(horns.n, horns.s, (0.0,) * 14)
    with ExoArms(one_bus(emu.path, method=method), angles) as arms:
        assert arms.readers[0].method_in_use == method
        checked, last_t = 0, None
        while checked < 30:
            r = arms.wait_valid(scaled(1.0))
            if r.t == last_t:
                time.sleep(0.003)
                continue
            last_t = r.t
            # the servos sampled the motion between the instruction and its reply: find the moment
            assert r.t_request <= r.t  # (how long a read takes is bench/bench_exo.py's)
            ts = np.arange(r.t_request, r.t + 1e-4, 1e-4) - emu.t0
            expected = np.array([joints(t) for t in ts])  # (times, 14) rad
            err = np.abs(expected - r.q).max(axis=1).min()
            assert err <= 1.0 * RAD_PER_COUNT + 1e-9, (checked, err / RAD_PER_COUNT)
            counts = np.array([horns.counts(joints(t)) for t in ts])
            assert np.abs(counts - r.counts).max(axis=1).min() <= 1
            checked += 1
        assert r.rates_hz[0] > 0  # how fast: bench/bench_exo.py


def test_two_buses_fill_the_g1_arm_order(make_emulator):
    left = make_emulator(EmulatorConfig.chain(7), fixed_counts([100 * k for k in range(1, 8)]))
    right = make_emulator(EmulatorConfig.chain(7), fixed_counts([-100 * k for k in range(1, 8)]))
    with ExoArms(ExoConfig.two_buses(left.path, right.path, latency_timer_ms=TEST_LATENCY_MS)) as arms:
        r = arms.wait_valid(scaled(1.0))
        assert r.counts.tolist() == [100, 200, 300, 400, 500, 600, 700, -100, -200, -300, -400, -500, -600, -700]
        assert len(r.rates_hz) == 2
        assert wait_until(lambda: all(x > 0 for x in arms.read().rates_hz))


def test_silent_servo_at_start_names_its_id_and_bus(make_emulator):
    emu = make_emulator(EmulatorConfig.chain(14, silent=[5]))
    with pytest.raises(ServoSilent, match=rf"servo ID 5 on bus {emu.path} does not answer") as e:
        ExoArms(one_bus(emu.path)).start()
    assert e.value.ids == [5]


def test_servo_going_silent_while_running_invalidates_then_recovers(make_emulator):
    emu = make_emulator(EmulatorConfig.chain(14))
    with ExoArms(one_bus(emu.path)) as arms:
        arms.wait_valid(scaled(1.0))
        emu.set_silent(9)
        r = wait_until(lambda: (x := arms.read()) is not None and not x.valid and x.errors[0] and x)
        assert r and "servo ID 9" in r.errors[0] and emu.path in r.errors[0]
        emu.set_silent(9, False)
        assert arms.wait_valid(scaled(3.0)).valid


def test_wrong_baud_is_reported_as_such(make_emulator):
    emu = make_emulator(EmulatorConfig.chain(14, baud=1_000_000))
    with pytest.raises(WrongBaud) as e:
        ExoArms(one_bus(emu.path, baud=57_600)).start()
    msg = str(e.value)
    assert f"no servo answered at 57600 baud on {emu.path}; wrong baud?" in msg
    assert "answers at 1000000 baud" in msg  # the scan found the right one


def test_lost_bus_is_marked_and_reopened(make_emulator, tmp_path):
    link = str(tmp_path / "exo0")
    cfg = EmulatorConfig.chain(14, link=link)
    emu = make_emulator(cfg, fixed_counts([1] * 14))
    with ExoArms(one_bus(link, reopen_every_s=0.1)) as arms:
        assert arms.wait_valid(scaled(1.0)).counts[0] == 1
        emu.stop()  # the adapter is unplugged
        r = wait_until(lambda: (x := arms.read()) is not None and x.errors[0] and "lost" in x.errors[0] and x)
        assert r and not r.valid and link in r.errors[0]
        make_emulator(cfg, fixed_counts([2] * 14))  # plugged back in (a new pty behind the same name)
        r = wait_until(lambda: (x := arms.read()) is not None and x.valid and x.counts[0] == 2 and x)
        assert r, arms.read()


def test_old_firmware_falls_back_to_sync_read(make_emulator):
    emu = make_emulator(EmulatorConfig.chain(14, firmware=45))
    with ExoArms(one_bus(emu.path)) as arms:
        assert arms.readers[0].method_in_use == "sync" and arms.wait_valid(scaled(1.0)).valid


def test_reader_waits_instead_of_spinning(make_emulator):
    """The stock SDK port spins a core per bus; ours sleeps in select (emulator included here).

    A ceiling on CPU per wall second: a slower or busier machine only lowers it (it reads less
    often), so it fails for a spinning reader, not for a slow machine. Figures: bench/bench_exo.py."""
    emu = make_emulator(EmulatorConfig.chain(14, wire=WireConfig(1.0)))
    with ExoArms(one_bus(emu.path)) as arms:
        arms.wait_valid(scaled(1.0))
        cpu0, t0 = time.process_time(), time.monotonic()
        time.sleep(1.0)
        cpu = (time.process_time() - cpu0) / (time.monotonic() - t0)
        rate = arms.read().rates_hz[0]
    assert rate > 0
    assert cpu < 0.8, f"{cpu:.0%} of a core for reader + emulator"


def test_setup_sets_return_delay_and_baud(make_emulator):
    emu = make_emulator(EmulatorConfig.chain(14, baud=57_600, return_delay_us=500))
    lines: list[str] = []
    report = setup(SetupConfig(emu.path, baud_now=57_600, baud_new=4_000_000, latency_timer_ms=TEST_LATENCY_MS), say=lines.append)
    assert all(emu.servo(i).table.get("return_delay_time") == 0 for i in range(1, 15))
    assert all(emu.servo(i).table.get("baud_rate") == ct.BAUD_TO_CODE[4_000_000] for i in range(1, 15))
    assert "no FTDI latency timer" in report.latency_note and "/sys/bus/usb-serial/devices" in report.latency_note
    assert any("answer at 4000000 baud" in line for line in lines)
    with ExoArms(one_bus(emu.path, baud=4_000_000)) as arms:
        assert arms.wait_valid(scaled(1.0)).valid


def test_unplugged_device_at_start_is_reported(tmp_path):
    with pytest.raises(BusLost, match="no such device"):
        ExoArms(one_bus(str(tmp_path / "nothing"), start_timeout_s=1.0)).start()


def test_factory_return_delay_still_reads_with_a_1ms_latency_timer(make_emulator):
    """14 x 500 µs of Return Delay is 7 ms, more than the SDK's own timeout leaves at 1 ms."""
    emu = make_emulator(EmulatorConfig.chain(14, return_delay_us=500, wire=WireConfig(1.0)))
    with ExoArms(one_bus(emu.path, latency_timer_ms=1)) as arms:
        assert arms.readers[0].return_delay_us == {i: 500 for i in range(1, 15)}
        arms.wait_valid(scaled(1.0))
        r = wait_until(lambda: (x := arms.read()) is not None and x.valid and x.rates_hz[0] > 0 and x)
        assert r, arms.read()  # reads succeed; how often (docs/devices.md §1.7: ~104 Hz): bench/bench_exo.py


def test_latency_note_tells_how_to_set_a_slow_ftdi_timer(monkeypatch):
    from homie_cockpit.devices.dynamixel import servo_setup

    monkeypatch.setattr(servo_setup, "read_latency_timer", lambda path: 16)
    note = servo_setup.latency_note("/dev/ttyUSB0")
    assert "16 ms" in note and "echo 1 | sudo tee /sys/bus/usb-serial/devices/ttyUSB0/latency_timer" in note
    assert 'ATTR{latency_timer}="1"' in note
    monkeypatch.setattr(servo_setup, "read_latency_timer", lambda path: 1)
    assert "1 ms: good" in servo_setup.latency_note("/dev/ttyUSB0")
