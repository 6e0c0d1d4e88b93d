"""When an episode starts and ends, from what the robot says it is doing.

An episode is a stretch in which a source holds the lease and drives (mode `teleop`, and
`auto` where asked): it starts with the first complete frame and ends once driving has
stopped for `end_after_s` (the operator let go, released the lease, or the link dropped
into `hold`). Episodes shorter than `min_frames` are dropped: a tap on the pedals is not
a demonstration.

Frames are stored at even steps of 1/fps (LeRobot's timestamps are frame_index / fps), so
a stretch without a complete frame (a stale camera, a late tick) must not be closed up:
that would store a 9 s motion as 5 s, and teach a policy to move too fast. Where the next
complete frame comes more than `max_gap_periods` after the last one, the episode is cut
there, and every stored frame stays within half a period of its true time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from homie_cli.options import opt
from homie_policy.recorder.dataset import Episode


@dataclass(frozen=True)
class SegmentConfig:
    modes: tuple[str, ...] = ("teleop",)
    end_after_s: float = 0.5
    min_frames: int = field(default=10, metadata=opt("drop shorter episodes", metavar="N"))
    max_frames: int | None = None  # split long sessions; None: no limit
    max_gap_periods: float = 1.5  # frames further apart than this (in 1/fps) cut the episode


@dataclass
class EpisodeBuffer:
    task: str
    vectors: dict[str, list[np.ndarray]] = field(default_factory=dict)
    images: dict[str, list[np.ndarray]] = field(default_factory=dict)
    times: list[float] = field(default_factory=list)
    drive_t0: float = 0.0  # when the first episode of this one's drive took its first frame

    def add(self, t: float, vectors: dict[str, np.ndarray], images: dict[str, np.ndarray]) -> None:
        self.times.append(t)
        for k, v in vectors.items():
            self.vectors.setdefault(k, []).append(v)
        for k, im in images.items():
            self.images.setdefault(k, []).append(im)

    def __len__(self) -> int:
        return len(next(iter(self.vectors.values()), []))

    def finish(self) -> Episode:
        return Episode(self.task, {k: np.stack(v) for k, v in self.vectors.items()}, dict(self.images),
                       np.asarray(self.times), drive_clock_s=float(self.times[0] - self.drive_t0))


class Segmenter:
    """Feed it one verdict per tick: `driving` and, if so, a frame; it hands back finished episodes."""

    def __init__(self, cfg: SegmentConfig, task: str, period_s: float = 0.1) -> None:
        self.cfg, self.task, self.period_s = cfg, task, period_s
        self.current: EpisodeBuffer | None = None
        self._idle_since: float | None = None
        self.dropped_short = 0
        self.cut_at_gaps = 0
        self.last_dropped: int | None = None  # frames of the newest episode dropped as too short
        self._cut = False  # the last episode was cut while driving went on: the next one continues it
        self._drive_t0 = 0.0  # the first frame of the drive in progress

    def tick(self, now: float, driving: bool, frame: tuple[dict, dict] | None) -> Episode | None:
        if driving and frame is not None:
            self._idle_since = None
            done = None
            if self.current is not None and now - self.current.times[-1] > self.cfg.max_gap_periods * self.period_s:
                self.cut_at_gaps += 1
                done = self._close(cut=True)
            if self.current is None:
                if not self._cut:
                    self._drive_t0 = now
                self.current = EpisodeBuffer(self.task, drive_t0=self._drive_t0)
                self._cut = False
            self.current.add(now, *frame)
            if self.cfg.max_frames is not None and len(self.current) >= self.cfg.max_frames:
                return done or self._close(cut=True)
            return done
        if self.current is None:
            return None
        if driving:  # driving, but this tick's frame was incomplete: the next complete one decides
            return None
        self._idle_since = now if self._idle_since is None else self._idle_since
        if now - self._idle_since >= self.cfg.end_after_s:
            return self._close()
        return None

    def flush(self) -> Episode | None:
        """At shutdown: the episode in progress, if long enough."""
        return self._close() if self.current is not None else None

    def _close(self, cut: bool = False) -> Episode | None:
        buf, self.current, self._idle_since, self._cut = self.current, None, None, cut
        if buf is None or len(buf) < self.cfg.min_frames:
            if buf is not None:
                self.dropped_short += 1
                self.last_dropped = len(buf)
            return None
        return buf.finish()


class TaskEpisodes:
    """Which task-scene episode a recorded episode belongs to: the one its last frame saw.

    A verdict read when the episode is saved can already be the next one's (the scene was
    reset for the next demonstration meanwhile); the scene's episode counter at each
    complete frame is what ties a recording to its verdict.
    """

    def __init__(self) -> None:
        self.current: int | None = None  # the task episode the newest complete frame saw

    def before_tick(self, frame_complete: bool, task_episode: int | None) -> int | None:
        """Call once a tick, before the segmenter: the task episode of an episode that closes in this tick."""
        previous = self.current
        if frame_complete:
            self.current = task_episode
            return previous  # an episode that closes as a frame arrives ended at the frame before
        return self.current

