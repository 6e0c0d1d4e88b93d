"""What the recorder listens to: the robot's state, the holder's command packets, a camera.

Each keeps only its newest value and when it arrived, so the 10 Hz sampler takes a
consistent snapshot without queues. The command stream is decoded with the same
never-raising codec as the robot's, and only packets from the lease holder count.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import zenoh

from homie_common.keys import RobotKeys
from homie_common.packet import CommandPacket, decode
from homie_common.state import RobotState, SimTask, unpack_sim_task


@dataclass(frozen=True)
class Stamped:
    value: object
    t_mono: float


class LatestStates:
    def __init__(self, session: zenoh.Session, keys: RobotKeys) -> None:
        self._lock = threading.Lock()
        self._latest: Stamped | None = None
        self.bad = 0
        self._sub = session.declare_subscriber(keys.state, self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        try:
            state = RobotState.from_bytes(sample.payload.to_bytes())
        except (ValueError, KeyError, TypeError):
            self.bad += 1
            return
        with self._lock:
            self._latest = Stamped(state, time.monotonic())

    def latest(self) -> Stamped | None:
        with self._lock:
            return self._latest

    def close(self) -> None:
        self._sub.undeclare()


class LatestCommands:
    """The newest valid packet of every source; malformed ones are counted, never kept."""

    def __init__(self, session: zenoh.Session, keys: RobotKeys) -> None:
        self._lock = threading.Lock()
        self._by_source: dict[int, Stamped] = {}
        self.rejected = 0
        self._sub = session.declare_subscriber(keys.cmd, self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        p = decode(sample.payload.to_bytes())
        with self._lock:
            if not isinstance(p, CommandPacket):
                self.rejected += 1
                return
            self._by_source[p.source_id] = Stamped(p, time.monotonic())

    def of(self, source_id: int | None) -> Stamped | None:
        with self._lock:
            return None if source_id is None else self._by_source.get(source_id)

    def close(self) -> None:
        self._sub.undeclare()


class LatestTask:
    """The task episode a simulated task scene reports with its sim state (None elsewhere),
    and the newest report of every episode seen, by the scene's episode counter: a recorded
    episode takes the verdict of the task episode its frames saw, however late it is saved
    (a verdict read at saving time can already be the next episode's, just reset)."""

    def __init__(self, session: zenoh.Session, keys: RobotKeys) -> None:
        self._lock = threading.Lock()
        self._latest: SimTask | None = None
        self._by_episode: dict[int, SimTask] = {}
        self._sub = session.declare_subscriber(keys.sim_state, self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        try:
            task = unpack_sim_task(sample.payload.to_bytes())
        except ValueError:
            return
        self.update(task)

    def update(self, task: SimTask | None) -> None:
        with self._lock:
            self._latest = task
            if task is not None:
                self._by_episode[task.episode] = task
                while len(self._by_episode) > 64:  # only the last few episodes can still be saved
                    del self._by_episode[min(self._by_episode)]

    def latest(self) -> SimTask | None:
        with self._lock:
            return self._latest

    def of_episode(self, episode: int | None) -> SimTask | None:
        with self._lock:
            return None if episode is None else self._by_episode.get(episode)

    def close(self) -> None:
        self._sub.undeclare()
