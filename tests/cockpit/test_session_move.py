"""After a half-open move (homie_drive/halfopen.py) the driver is on a new Zenoh session, and
what else listened on the old one moves with it: the operator page's video, π_auto's camera
and state. Left behind, they went deaf with the old session: the page's FPV froze while the
robot drove again, and a policy that sees nothing fresh sends nothing but holds, for good.

Real sessions over loopback: the robot's side publishes camera frames and states; the
driver's first session is closed after the move, so only what moved hears anything."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from homie_cockpit.cli import page_cameras
from homie_cockpit.web.server import WebCockpit
from homie_common.keys import RobotKeys
from homie_common.profiles import load_profile
from homie_common.session import ShutdownSignal, ZenohOptions, open_session
from homie_common.state import RobotState
from homie_drive.config import DriveConfig
from homie_drive.driver import Driver
from homie_video.publisher import FramePublisher
from homie_video.sources.pattern import PatternSource
from tests.video.helpers import listening_session, wait_until

ROBOT = "g1a"
CHECKPOINT = Path(__file__).parents[2] / "artifacts" / "pi_auto" / "squat-pick"


@pytest.fixture
def rig(port):
    """(driver, its first session): the robot's side sends a frame and a state every 50 ms."""
    robot = listening_session(port)
    connect = ZenohOptions(connect=[f"tcp/127.0.0.1:{port}"])
    first = open_session(connect)
    opened = []

    def fresh():
        opened.append(open_session(connect))
        return opened[-1]

    driver = Driver(DriveConfig(source_id=901, rt_priority=0), load_profile("g1"), None, first, ShutdownSignal(),
                    open_session=fresh)
    keys, stop = RobotKeys(ROBOT), threading.Event()
    frames = FramePublisher(robot, keys.video("head"), "head", quality=80)
    states = robot.declare_publisher(keys.state)

    def send():
        src = PatternSource(320, 240)
        while not stop.wait(0.05):
            frames.publish(src.read())
            states.put(RobotState(robot=ROBOT, t_ns=time.time_ns(), mode="hold").to_bytes())

    sender = threading.Thread(target=send, daemon=True)
    sender.start()
    try:
        yield driver, first
    finally:
        stop.set()
        sender.join(2.0)
        driver.close()
        first.close()  # closing a closed session is a no-op
        for s in opened:
            s.close()
        robot.close()


def moved(driver: Driver, first) -> int:
    """The move the half-open watch makes, then the old session gone: what stayed on it hears
    nothing. Returns when (time.time_ns) the old session was closed."""
    driver._move_session("a test")
    assert driver.session is not first
    first.close()
    return time.time_ns()


def frame_since(receiver, t_ns: int) -> bool:
    """A frame captured after `t_ns` arrives at `receiver`."""
    return wait_until(lambda: (f := receiver.latest()) is not None and f.t_capture_ns > t_ns, 10.0)


def test_the_operator_pages_video_moves_with_the_driver(rig):
    driver, first = rig
    cameras = page_cameras(driver, "head", "outside")
    video, outside = cameras(ROBOT)
    page = WebCockpit(driver, video, "127.0.0.1", 0, outside=outside, cameras=cameras)
    driver.on_moved.append(lambda _fresh: page.reopen())
    driver.on_moved.insert(0, lambda _fresh: 1 / 0)  # one listener failing does not stop the others
    try:
        assert page.video.wait_frame(10.0) is not None
        t_ns = moved(driver, first)
        assert frame_since(page.video, t_ns), "the page's FPV stayed on the old session"
        assert page.outside is not outside  # reopened too
    finally:
        for receiver in {video, outside, page.video, page.outside}:
            receiver.close()


def test_pi_autos_camera_and_state_move_with_the_driver(rig):
    from homie_policy.auto.driver import PolicyInput

    driver, first = rig
    policy = PolicyInput(CHECKPOINT, first, ROBOT, load_profile("g1"))
    driver.on_moved.append(lambda fresh: policy.attach(fresh, ROBOT))
    try:
        assert policy.video.wait_frame(10.0) is not None
        assert wait_until(lambda: policy.states.latest() is not None, 10.0)
        t_ns, t_moved = moved(driver, first), time.monotonic()
        assert frame_since(policy.video, t_ns), "the policy's camera stayed on the old session"
        assert wait_until(lambda: (s := policy.states.latest()) is not None and s.t_mono > t_moved, 10.0), \
            "the policy's robot state stayed on the old session"
    finally:
        policy.close()
