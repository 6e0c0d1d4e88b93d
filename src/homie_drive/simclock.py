"""The robot's simulated time as a cockpit's input clock (`--clock sim`).

A script played on the wall clock runs at the machine's pace, not the robot's: on a busy
machine the simulation ran at 0.2-0.98x real time, so a scripted handover's hands met
early or late and the apple fell (3 of 3 live runs), while the same scripts rehearsed on
simulated time handed it over. Every robot state carries the simulation's time
(`loop.sim_time_ms`, 50 Hz); this clock follows it, stepping on between two states by
at most one control period, so a script plays the same on any machine, and two cockpits
of one shared world play in step when they name the same `--start-at` (simulated
seconds).
"""

from __future__ import annotations

import logging
import threading
import time

log = logging.getLogger("homie.cockpit")
BETWEEN_STATES_S = 0.02  # one control period: how far the clock runs on past the newest state


class SimClock:
    def __init__(self, start_at: float | None = None) -> None:
        """`start_at`: the input's time zero, in simulated seconds (None: the first state's time)."""
        self.start_at = start_at
        self._lock = threading.Lock()
        self._sim: float | None = None  # newest state's simulated time (s)
        self._mono = 0.0  # when it arrived
        self._last = float("-inf")
        self._zero: float | None = None

    def on_state(self, state, _t_arrive_ns: int = 0) -> None:
        """A StateWatch listener."""
        ms = state.loop.get("sim_time_ms") if isinstance(state.loop, dict) else None
        if ms is None:
            return
        with self._lock:
            self._sim, self._mono = ms / 1000.0, time.monotonic()

    def now(self) -> float | None:
        """The input's time (s) on the robot's clock; None before the first state."""
        with self._lock:
            if self._sim is None:
                return None
            sim = self._sim + min(time.monotonic() - self._mono, BETWEEN_STATES_S)
            if self._zero is None:
                self._zero = sim if self.start_at is None else self.start_at
                if self.start_at is not None and sim > self.start_at + 0.5:
                    log.warning("the robot's simulated time is already %.1f s, past --start-at %g: this script "
                                "starts %.1f s late", sim, self.start_at, sim - self.start_at)
            self._last = max(self._last, sim - self._zero)  # never backwards (a state overtaken by a newer one)
            return self._last
