"""Real-time promotion of communication threads, in a child process so the test runner stays normal."""

import subprocess
import sys

CHILD = r"""
import os, threading, time
from homie_common.realtime import RealtimePromoter, current_thread_id
ready = threading.Event(); done = threading.Event(); tid = []
def worker():
    tid.append(threading.get_native_id()); ready.set(); done.wait()
threading.Thread(target=worker).start(); ready.wait()
p = RealtimePromoter(7, exclude={current_thread_id()})
p.refresh()
main = os.sched_getscheduler(current_thread_id())
other = os.sched_getscheduler(tid[0])
done.set()
print(p.enabled, main == os.SCHED_OTHER, other == os.SCHED_FIFO, p.promoted)
"""


def test_promotes_other_threads_or_reports_no_permission():
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=30, check=True)
    enabled, main_normal, other_fifo, promoted = out.stdout.split()
    assert main_normal == "True"  # the excluded (control) thread is never touched
    if enabled == "True":
        assert other_fifo == "True" and int(promoted) >= 1
    else:  # no permission here: promotion switched itself off, nothing half-done
        assert other_fifo == "False" and int(promoted) == 0


def test_priority_zero_disables():
    from homie_common.realtime import RealtimePromoter

    p = RealtimePromoter(0)
    p.refresh()
    assert not p.enabled and p.promoted == 0
