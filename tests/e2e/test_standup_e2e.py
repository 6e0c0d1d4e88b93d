"""After an e-stop the simulated G1 lies on the floor; the page's Stand up puts it back on
its legs, and the same cockpit drives it again, without restarting anything.

The actions go through the operator page's own websocket (the cockpit's `--web`), as the
buttons send them, from a plain client: no browser needed for what the robot does.
"""

from __future__ import annotations

import asyncio
import json
import time

import aiohttp
import pytest

from homie_common.state import gravity_xy
from tests.conftest import free_port
from tests.e2e.procs import cockpit, watched_robot
from tests.timing import scaled

pytestmark = pytest.mark.e2e
TOKEN = "standup-test-token"


def page_action(web_port: int, action: str, token: str | None = TOKEN) -> dict:
    """Press one of the page's buttons: the reply the page would show."""
    async def press() -> dict:
        async with aiohttp.ClientSession() as http:
            deadline = time.monotonic() + scaled(10)
            while True:  # the cockpit takes a moment to start serving
                try:
                    ws = await http.ws_connect(f"http://127.0.0.1:{web_port}/ws")
                    break
                except aiohttp.ClientError:
                    if time.monotonic() > deadline:
                        raise
                    await asyncio.sleep(0.2)
            async with ws:
                if token:
                    await ws.send_str(json.dumps({"action": "auth", "token": token}))
                await ws.send_str(json.dumps({"action": action}))
                async for msg in ws:
                    m = json.loads(msg.data) if msg.type == aiohttp.WSMsgType.TEXT else {}
                    if m.get("type") == "result" and m.get("action") == action:
                        return m
        raise AssertionError(f"no answer to {action}")
    return asyncio.run(press())


def test_estop_fall_standup_and_drive_again(tmp_path, port):
    with watched_robot(port, tmp_path / "robot.log") as (_robot, rec):  # on the shipped π_loco, no harness
        script = tmp_path / "still.txt"
        script.write_text("0 vx=0\n600\n")
        web_port = free_port()
        c = cockpit(port, tmp_path / "cockpit.log", "--input", "script", str(script), "--web", f"127.0.0.1:{web_port}",
                    "--web-token", TOKEN, "--source-id", "777")
        try:
            assert rec.wait_for(lambda s: s.mode == "teleop", timeout=30), f"never drove:\n{c.output()}"
            assert page_action(web_port, "estop")["ok"]
            assert rec.wait_for(lambda s: s.mode == "damping", timeout=5)
            lying = rec.wait_for(lambda s: gravity_xy(s.imu_quat) > 0.8, timeout=20)
            assert lying is not None, f"limp, the robot never lay down: tilt {gravity_xy(rec.latest().imu_quat):.2f}"
            # Engage would put a robot on the floor in hold and the fall detector straight back in damping.
            reply = page_action(web_port, "engage")
            assert not reply["ok"] and "lying down" in reply["reason"]
            # Only the holder stands it up: without the page's token the button does nothing.
            assert "no control token" in page_action(web_port, "standup", token=None)["reason"]
            assert rec.latest().mode == "damping"
            reply = page_action(web_port, "standup")
            assert reply["ok"], reply
            # Harness for a second, then π_loco; the cockpit's packets pass the engage gate again.
            driving = rec.wait_for(lambda s: s.mode == "teleop", timeout=20)
            assert driving is not None, f"not driven after the stand-up: {rec.latest().mode} ({rec.latest().reason})"
            t0 = time.monotonic()
            accepted0 = driving.counters["accepted"]
            upright = []
            while time.monotonic() - t0 < scaled(3):  # it stays up on its own legs, and keeps taking packets
                s = rec.latest()
                upright.append((s.mode, round(gravity_xy(s.imu_quat), 2), round(s.base_height, 2)))
                time.sleep(0.1)
            assert all(m == "teleop" and t < 0.3 and h > 0.65 for m, t, h in upright), upright
            assert rec.latest().counters["accepted"] > accepted0 and rec.latest().lease_holder == 777
        finally:
            c.stop()
