"""Real-time promotion of communication threads, in a child process so the test runner stays normal."""

import subprocess
import sys

from tests.timing import scaled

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
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=scaled(30), check=True)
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


CHILD_TWO_LOOPS = r"""
import os, threading
from homie_common.realtime import RealtimePromoter, current_thread_id, keep_normal_priority
ready = threading.Barrier(3); done = threading.Event(); tids = {}
def worker(name, control):
    tids[name] = threading.get_native_id()
    if control:
        keep_normal_priority(tids[name])
    ready.wait(); done.wait()
for name, control in (("loop_b", True), ("comm", False)):
    threading.Thread(target=worker, args=(name, control)).start()
ready.wait()
keep_normal_priority(current_thread_id())  # this thread is robot a's control loop
p = RealtimePromoter(7)  # robot a's promoter knows nothing of robot b
p.refresh()
policy = {n: os.sched_getscheduler(t) for n, t in tids.items()}
done.set()
print(p.enabled, policy["loop_b"] == os.SCHED_OTHER, policy["comm"] == os.SCHED_FIFO)
"""


def test_one_robots_promoter_leaves_another_robots_control_loop_alone():
    """Two robot services in one process (a shared world): neither promotes the other's physics loop."""
    out = subprocess.run([sys.executable, "-c", CHILD_TWO_LOOPS], capture_output=True, text=True, timeout=scaled(30), check=True)
    enabled, loop_b_normal, comm_fifo = out.stdout.split()
    assert loop_b_normal == "True"
    assert comm_fifo == ("True" if enabled == "True" else "False")
