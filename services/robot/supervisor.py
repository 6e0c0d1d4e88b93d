"""The robot's mode: who drives, and what happens when nobody does.

First stop levels (the safety issue completes them): `idle` until the first valid
command; `teleop`/`auto` while valid commands arrive; `hold` once none has arrived for
the watchdog period (loco command zero, upper body keeps its last targets); `damping`,
latched, on an ESTOP flag.
"""

from __future__ import annotations

from dataclasses import dataclass

from homie_common.packet import Flag
from homie_robot.intake import AcceptedCommand


@dataclass
class Supervisor:
    watchdog_ns: int
    mode: str = "idle"
    reason: str = "no command yet"
    watchdog_trips: int = 0
    _estopped: bool = False

    @property
    def driving(self) -> bool:
        return self.mode in ("teleop", "auto")

    def update(self, latest: AcceptedCommand | None, now_mono_ns: int) -> str:
        if self._estopped:
            return self.mode
        if latest is None:
            return self.mode
        p = latest.packet
        if p.has(Flag.ESTOP):
            self._estopped = True
            self.mode, self.reason = "damping", f"ESTOP flag from source {p.source_id}"
        elif now_mono_ns - latest.mono_ns <= self.watchdog_ns:
            auto = p.has(Flag.SOURCE_AUTO)
            self.mode = "auto" if auto else "teleop"
            self.reason = f"driven by source {p.source_id}"
        elif self.mode != "hold":
            if self.driving:
                self.watchdog_trips += 1
            self.mode = "hold"
            self.reason = f"no valid command for {self.watchdog_ns / 1e6:.0f} ms"
        return self.mode
