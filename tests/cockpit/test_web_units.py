"""The operator page's pieces that need no browser: its options, who counts as loopback,
and the robot's condition in words."""

from __future__ import annotations

import numpy as np
import pytest

from homie_cockpit.web.config import WebConfig
from homie_cockpit.web.server import condition, is_loopback
from homie_common.state import RobotState, gravity_xy, realtime_note


def test_web_options():
    assert WebConfig().token == "random" and WebConfig(token="none").token == "none"
    with pytest.raises(ValueError, match="at least 8"):
        WebConfig(token="short")
    with pytest.raises(ValueError, match="origins like"):
        WebConfig(origins="cockpit.lab")
    assert WebConfig(origins="https://a.lab, http://b.lab:8080").origin_list == ["https://a.lab", "http://b.lab:8080"]


@pytest.mark.parametrize("host, loop", [("127.0.0.1", True), ("localhost", True), ("::1", True), ("[::1]", True),
                                        ("0.0.0.0", False), ("192.168.1.5", False), ("cockpit.lab", False)])
def test_loopback(host, loop):
    assert is_loopback(host) is loop


def lying_quat() -> np.ndarray:
    a = np.pi / 2  # pitched onto its back
    return np.array([np.cos(a / 2), 0.0, np.sin(a / 2), 0.0])


def test_tilt_and_condition():
    up = RobotState(robot="g1a", t_ns=1, mode="teleop", base_height=0.78, loco=np.array([0, 0, 0, 0.74], np.float32))
    assert gravity_xy(up.imu_quat) == pytest.approx(0.0) and gravity_xy(lying_quat()) == pytest.approx(1.0)
    assert condition(up).startswith("standing (pelvis 0.78")
    up.loco = np.array([0.4, 0, 0, 0.55], np.float32)
    assert condition(up).startswith("squatting, walking")
    down = RobotState(robot="g1a", t_ns=1, mode="damping", imu_quat=lying_quat())
    assert "Stand up" in condition(down)
    limp = RobotState(robot="g1a", t_ns=1, mode="damping")
    assert "Engage" in condition(limp)


def test_realtime_note():
    assert realtime_note({}) == ""  # a real robot: no simulated clock
    assert realtime_note({"rtf": 0.98}) == "sim 0.98x real time"
    assert "SLOW" in realtime_note({"rtf": 0.5})


def test_origin_check():
    from aiohttp.test_utils import make_mocked_request

    from homie_cockpit.web.server import WebCockpit

    def ok(page: WebCockpit, origin: str | None, host: str = "127.0.0.1:8080") -> bool:
        headers = {"Host": host, **({"Origin": origin} if origin else {})}
        return page.origin_ok(make_mocked_request("GET", "/ws", headers=headers))

    local = WebCockpit(None, None, "127.0.0.1", 8080, WebConfig(origins="https://cockpit.lab"))
    assert ok(local, "http://127.0.0.1:8080") and ok(local, "http://localhost:8080") and ok(local, None)
    assert ok(local, "https://cockpit.lab")  # the reverse proxy the operator named
    assert not ok(local, "http://127.0.0.1:9999") and not ok(local, "http://evil.example") and not ok(local, "null")
    assert not ok(local, "http://evil.example:8080", host="evil.example:8080")  # a rebinding page, on loopback
    lan = WebCockpit(None, None, "0.0.0.0", 8080)
    assert ok(lan, "http://192.168.1.5:8080", host="192.168.1.5:8080") and not ok(lan, "http://evil.example")
    v6 = WebCockpit(None, None, "::1", 8080)
    assert ok(v6, "http://[::1]:8080") and v6.address.startswith("http://[::1]:8080/#token=")
