"""`--zenoh-config FILE` drives the session; a broken file is a clear error."""

from __future__ import annotations

import subprocess

import pytest

from tests.e2e.procs import Proc, StateRecorder, console_script
from tests.timing import scaled

pytestmark = pytest.mark.e2e


def test_robot_listens_where_its_config_file_says(tmp_path, port):
    cfg = tmp_path / "robot.json5"
    cfg.write_text(
        '{ mode: "peer", // comments are fine\n'
        f'  listen: {{ endpoints: ["tcp/127.0.0.1:{port}"] }}, scouting: {{ multicast: {{ enabled: false }} }} }}\n'
    )
    proc = Proc([console_script("homie-robot"), "--sim", "--zenoh-config", str(cfg)], tmp_path / "robot.log")
    rec = StateRecorder(port)
    try:
        rec.wait_ready(proc)
    finally:
        rec.close()
        proc.stop()


@pytest.mark.parametrize("text, message", [(None, "no such file"), ("{ mode: ", "zenoh config")])
def test_bad_config_file(tmp_path, text, message):
    cfg = tmp_path / "bad.json5"
    if text is not None:
        cfg.write_text(text)
    r = subprocess.run(
        [console_script("homie-robot"), "--sim", "--zenoh-config", str(cfg)],
        capture_output=True, text=True, timeout=scaled(30), stdin=subprocess.DEVNULL,
    )
    assert r.returncode == 2 and message in r.stderr and str(cfg) in r.stderr
