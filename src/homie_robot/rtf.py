"""How fast the simulation runs against the wall clock, published with every state.

A simulated robot on a busy machine falls behind: its control loop overruns and each
tick still advances the physics by one period, so the world moves slower than real time.
Nothing else tells the operator (or a script that plays on the wall clock) that a second
of theirs is half a second of the robot's. The factor is simulated seconds per wall
second over the last `window_s`; 1.0 is real time.
"""

from __future__ import annotations

import collections


class RealTimeFactor:
    def __init__(self, window_s: float = 2.0) -> None:
        self.window_s = window_s
        self._samples: collections.deque[tuple[float, float]] = collections.deque()

    def update(self, wall_s: float, sim_s: float) -> float | None:
        """Add one (wall, sim) reading; the factor over the window, None until a window's worth.
        Simulated time that went back (a task scene reset its world) starts a new window: across
        the reset the factor would come out negative."""
        if self._samples and sim_s < self._samples[-1][1]:
            self._samples.clear()
        self._samples.append((wall_s, sim_s))
        while len(self._samples) > 2 and wall_s - self._samples[1][0] >= self.window_s:
            self._samples.popleft()
        w0, s0 = self._samples[0]
        if wall_s - w0 < self.window_s / 2:
            return None
        return (sim_s - s0) / (wall_s - w0)
