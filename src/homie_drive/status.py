"""The operator's status line: send rate, robot mode and command latency read back from state."""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable

import zenoh

from homie_common.keys import RobotKeys
from homie_common.state import RobotState, realtime_note, rejections


class StateWatch:
    """The latest robot state, parsed as it arrives (50 Hz), with its arrival time.

    Read by the sender loop and by the web page from their own threads; `listeners`
    see every state with the wall-clock time it arrived, which the command-path stage
    figures need for the clock offset (a poll would add up to a send period to it).
    """

    def __init__(self, session: zenoh.Session, keys: RobotKeys) -> None:
        self.latest: RobotState | None = None
        self.arrived_at: float | None = None  # monotonic time the latest good state arrived
        self.bad = 0
        self.listeners: list[Callable[[RobotState, int], None]] = []
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(keys.state, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        t_arrive = time.time_ns()
        try:
            state = RobotState.from_bytes(sample.payload.to_bytes())
        except (ValueError, KeyError, TypeError):
            with self._lock:
                self.bad += 1
            return
        with self._lock:
            self.latest, self.arrived_at = state, time.monotonic()
            listeners = list(self.listeners)
        for listener in listeners:
            listener(state, t_arrive)

    def poll(self) -> RobotState | None:
        with self._lock:
            return self.latest

    def close(self) -> None:
        self._sub.undeclare()


def format_status(rate_hz: float, sent: int, state: RobotState | None, source_id: int | None = None) -> str:
    me = f"source {source_id} " if source_id is not None else ""
    if state is None:
        return f"{me}sending {rate_hz:6.1f} Hz ({sent} sent) | robot: no state yet"
    lat = state.latency
    latency = (
        f"latency p50 {lat['p50_ns'] / 1e6:.2f} ms p99 {lat['p99_ns'] / 1e6:.2f} ms"
        if lat.get("n")
        else "latency -"
    )
    c = state.counters
    rejected = rejections(c)
    if source_id is not None and state.lease_holder != source_id:
        me += f"(NOT the lease holder: {state.lease_holder}) "
    sim = realtime_note(state.loop)
    return (
        f"{me}sending {rate_hz:6.1f} Hz ({sent} sent) | robot {state.mode} ({state.reason}) | {latency} | "
        f"accepted {c.get('accepted', 0)} rejected {rejected}"
        + (f" (+{c['repeats']} repeats)" if c.get("repeats") else "")
        + (f" | {sim}" if sim else "")
    )


class StatusLine:
    """Rewrites one line on a terminal; prints a line every few seconds otherwise."""

    def __init__(self, stream=sys.stderr, period_s: float | None = None) -> None:
        self.stream = stream
        self.tty = stream.isatty()
        self.period_s = period_s if period_s is not None else (0.25 if self.tty else 2.0)
        self._next = 0.0

    def show(self, text: str, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now < self._next:
            return
        self._next = now + self.period_s
        if self.tty:
            self.stream.write("\r\x1b[2K" + text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def end(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
