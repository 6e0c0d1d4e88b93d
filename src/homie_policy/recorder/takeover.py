"""Which recorded episodes are interventions, and what the policy's clock read when each began.

DAgger's raw material is an operator taking the robot over from a policy (an autonomous lease
holder) and driving it from wherever the policy left it. The recorder sees only the robot's
state at its 10 Hz ticks: who holds the lease, whether that holder is autonomous, the mode.
From those this watch keeps when the robot began to follow an autonomous holder and when an
operator took the lease from it; the next episode that begins after the takeover is an
intervention, and its first frame's time minus the policy's start is the policy's clock then
(a clocked policy trains on the clock it would have read there: homie_policy.auto.data).

An episode cut in two at a gap in the data (episodes.py) is still one drive: the piece after
the cut is an intervention if the piece before it was, with its own clock.

An operator who takes over and then lets the lease lapse before driving (a cockpit whose
input is slow to start) and takes it back is still taking over; any other new holder starts
afresh.
"""

from __future__ import annotations


class TakeoverWatch:
    def __init__(self) -> None:
        self._holder: int | None = None
        self._holder_auto = False  # the last holder seen was autonomous (kept through a lapse)
        self._auto_since: float | None = None  # when the robot began to follow the present autonomous holder
        self._takeover_at: float | None = None
        self._taken_by: int | None = None
        self._taken_from_since: float | None = None  # the policy taken over from: when it began
        self._claimed: tuple[float | None] | None = None  # the last claimed intervention's policy start

    def follow(self, now: float, holder: int | None, auto: bool, mode: str) -> None:
        """One state: the lease holder (None: nobody), whether it is autonomous, the robot's mode."""
        if holder is not None and holder != self._holder:
            if self._holder_auto and not auto:
                self._takeover_at, self._taken_by = now, holder  # an operator took the robot from a policy
                self._taken_from_since = self._auto_since
            elif not (holder == self._taken_by and self._takeover_at is not None):
                self._takeover_at = None
            self._auto_since, self._claimed = None, None
        if holder is not None:
            self._holder, self._holder_auto = holder, auto
        else:
            self._holder = None
        if mode == "auto" and auto and holder is not None and self._auto_since is None:
            self._auto_since = now

    def claim(self, first_frame_t: float, continues: bool = False) -> tuple[bool, float | None]:
        """For an episode whose first frame was taken at `first_frame_t` (the same clock as `now`):
        (an intervention?, the policy's clock at that frame or None). An intervention is claimed
        once: the operator's next episode is its own, unless it takes over again; an episode
        that `continues` one cut in the same drive is what that one was."""
        if continues and self._claimed is not None:
            since = self._claimed[0]
            return True, None if since is None else float(first_frame_t - since)
        self._claimed = None
        if self._takeover_at is None or first_frame_t < self._takeover_at:
            return False, None
        clock = None if self._taken_from_since is None else float(first_frame_t - self._taken_from_since)
        self._takeover_at, self._claimed = None, (self._taken_from_since,)
        return True, clock
