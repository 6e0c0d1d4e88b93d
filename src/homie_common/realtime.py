"""Real-time scheduling for the threads that carry commands.

Measured on this project's 2-core machine: while any CPU-bound work runs (the robot's
physics, or an unrelated process), a command packet waits for the scheduler behind it,
and the p99 command latency at 1 kHz rises from about 0.2 ms to about 1.7 ms. Putting
the communication threads (Zenoh's runtime, the receive thread, the cockpit's sender)
under SCHED_FIFO removes that wait. Without permission (not root, no CAP_SYS_NICE, no
rtprio limit) it is skipped with one log line: everything works, only the tail is longer.
"""

from __future__ import annotations

import logging
import os
import threading

log = logging.getLogger("homie.realtime")

# Threads no promoter may touch, whichever promoter it is: in a process that runs several
# robots, one service's promoter must not put another robot's physics loop under SCHED_FIFO.
_NORMAL: set[int] = set()


def keep_normal_priority(tid: int) -> None:
    """Mark a compute thread (a control loop) as never to be promoted in this process."""
    _NORMAL.add(tid)


class RealtimePromoter:
    """Puts every thread of this process, but the excluded ones, under SCHED_FIFO.

    Zenoh starts its threads on its own schedule, so `refresh()` re-checks cheaply (one
    directory listing) and promotes threads that appeared since the last call.
    """

    def __init__(self, priority: int, exclude: set[int] | None = None) -> None:
        self.priority = priority
        self.exclude = set(exclude or ())
        self.enabled = priority > 0 and hasattr(os, "sched_setscheduler")
        self._seen: set[int] = set()
        self.promoted = 0

    def refresh(self) -> None:
        if not self.enabled:
            return
        try:
            tids = {int(t) for t in os.listdir("/proc/self/task")}
        except OSError:
            self.enabled = False
            return
        for tid in tids - self._seen - self.exclude - _NORMAL:
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(self.priority))
                self.promoted += 1
            except PermissionError:
                log.info(
                    "real-time priority not permitted (needs root, CAP_SYS_NICE or an rtprio limit): "
                    "commands still flow, with longer latency tails under CPU load"
                )
                self.enabled = False
                return
            except (OSError, ValueError):
                pass  # the thread ended meanwhile
        self._seen = tids


def current_thread_id() -> int:
    return threading.get_native_id()
