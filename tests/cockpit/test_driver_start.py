"""`--start-at`: the input's clock starts at a given wall-clock time, so two scripted cockpits
started one after the other still play their scripts in step."""

import time

from homie_common.profiles import load_profile
from homie_common.session import ShutdownSignal, ZenohOptions, open_session
from homie_drive.config import DriveConfig
from homie_drive.driver import Driver
from homie_drive.frame import TeleopFrame


class ClockInput:
    """Records the input time of each read; ends after `n` reads."""

    def __init__(self, profile, n: int) -> None:
        self.profile, self.n, self.times = profile, n, []

    def start(self) -> None:
        pass

    def read(self, t: float) -> TeleopFrame | None:
        self.times.append((t, time.time()))
        if len(self.times) > self.n:
            return None
        p = self.profile
        return TeleopFrame(arms=p.default_pose[p.arm_idx], hands=None, loco=None)

    def close(self) -> None:
        pass


def drive_once(port: int, start_at: float | None) -> list[tuple[float, float]]:
    profile = load_profile("g1")
    session = open_session(ZenohOptions(listen=[f"tcp/127.0.0.1:{port}"]))
    try:
        device = ClockInput(profile, 20)
        # rt_priority 0: the sender loop runs on this (pytest's) thread, which must stay a normal
        # thread, or every process the later tests start would inherit SCHED_FIFO from it
        cfg = DriveConfig(rate_hz=50, start_at=start_at, rt_priority=0)
        Driver(cfg, profile, device, session, ShutdownSignal()).run()
        return device.times
    finally:
        session.close()


def test_the_input_clock_counts_from_start_at(port):
    start_at = time.time() + 2.0
    times = drive_once(port, start_at)
    for t, wall in times:  # the input's time is the wall clock's distance to start_at, negative before it
        assert abs(t - (wall - start_at)) < 0.05
    assert times[0][0] < -1.0 and times[-1][0] > times[0][0]


def test_without_start_at_the_clock_starts_with_the_loop(port):
    times = drive_once(port, None)
    assert 0 <= times[0][0] < 0.5 and all(b[0] > a[0] for a, b in zip(times, times[1:]))
