"""The fixed-rate loop counts overruns and stops on its event."""

import threading
import time

from homie_common.rate import RateLoop, RateMeter


def test_stall_is_counted_as_one_overrun_without_catch_up_burst():
    loop = RateLoop(200.0)
    loop.wait()
    time.sleep(0.05)  # ten periods late
    loop.wait()
    # Floors on time only (a busier machine sleeps longer, never shorter), so load cannot fail them.
    assert loop.stats.overruns == 1 and loop.stats.max_late_ns > 40_000_000
    t = time.monotonic()
    loop.wait()  # the schedule restarted from the stall: this waits about one period
    assert time.monotonic() - t > 0.002
    assert loop.stats.ticks == 3


def test_stop_event_ends_wait():
    stop = threading.Event()
    loop = RateLoop(0.5, stop=stop)
    loop.wait()
    threading.Timer(0.05, stop.set).start()
    assert loop.wait() is False


def test_rate_meter_counts_a_window():
    m = RateMeter(window_s=1.0)
    for i in range(11):
        m.tick(i * 10_000_000)  # 100 Hz for 0.1 s
    assert abs(m.rate(100_000_000) - 100.0) < 1e-6
    assert m.rate(5_000_000_000) == 0.0
