"""The emulator as its own program: prints its pty path, serves until SIGTERM, cleans up."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np

from homie_cockpit.devices.dynamixel.exo import ExoArms, ExoConfig

from tests.cockpit.devices.helpers import TEST_LATENCY_MS
from tests import reaper
from tests.timing import scaled


def test_emulate_prints_the_pty_and_serves_the_waving_arms(tmp_path):
    link = tmp_path / "exo"
    proc = reaper.spawn(
        [sys.executable, "-m", "homie_cockpit.devices.dynamixel.cli", "emulate", "--wire", "--link", str(link)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        pty = proc.stdout.readline().strip()
        assert pty.startswith("/dev/pts/") and os.path.realpath(link) == pty
        with ExoArms(ExoConfig.one_bus(pty, latency_timer_ms=TEST_LATENCY_MS)) as arms:
            first = arms.wait_valid(scaled(2.0))
            assert np.all(np.abs(first.q) < 1.2)  # the built-in wave stays near the zero pose
            moved = False
            for _ in range(100):
                r = arms.wait_valid(scaled(1.0))
                if np.abs(r.q - first.q).max() > 0.01:
                    moved = True
                    break
                time.sleep(0.02)
            assert moved, "the arms should wave"
            assert r.rates_hz[0] > 0  # reads counted; the rate the wire model allows: bench/bench_exo.py
    finally:
        proc.send_signal(signal.SIGTERM)
        _out, err = proc.communicate(timeout=scaled(5))
    assert proc.returncode == 0, err
    assert "14 emulated XL330-M288-T" in err
    assert not link.exists()  # the stable name goes with the emulator
