"""Runs beside the robot (same host or namespace): pools the robot's per-packet latency
samples and its counters for a while, then writes one JSON file.

    python bench/suite/collect_state.py ENDPOINT ROBOT SECONDS OUT [ZENOH_CONFIG]

SECONDS is the most it waits; SIGTERM ends it sooner, still writing OUT.
"""

from __future__ import annotations

import json
import sys
import threading
from pathlib import Path

import numpy as np

from homie_common.keys import RobotKeys
from homie_common.session import ShutdownSignal, ZenohOptions, open_session
from homie_common.state import RobotState


def growth(before: dict, after: dict) -> dict:
    """How much each counter (nested dicts included) grew over the run."""
    out = {}
    for k, v in after.items():
        if isinstance(v, dict):
            out[k] = growth(before.get(k) or {}, v)
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[k] = v - before.get(k, 0)
    return out


def main() -> None:
    endpoint, robot, seconds, out = sys.argv[1], sys.argv[2], float(sys.argv[3]), Path(sys.argv[4])
    cfg = Path(sys.argv[5]) if len(sys.argv) > 5 else None
    chunks, first, last, trips = [], None, None, 0
    lock = threading.Lock()

    def on_state(sample) -> None:
        nonlocal first, last, trips
        s = RobotState.from_bytes(sample.payload.to_bytes())
        with lock:
            first = first or s
            last = s
            if s.mode in ("teleop", "auto", "engaging"):  # a trip while driving shows in a later driving state
                trips = max(trips, s.counters.get("watchdog_trips", 0))
            if s.latency_samples_us is not None:
                chunks.append(s.latency_samples_us)

    stop = ShutdownSignal().install()  # the suite stops it once the cockpit is done
    with open_session(ZenohOptions(connect=[endpoint], config_file=cfg)) as session:
        sub = session.declare_subscriber(RobotKeys(robot).state, on_state)
        stop.wait(seconds)
        sub.undeclare()
    lat = np.concatenate(chunks) if chunks else np.zeros(0, dtype=np.int32)
    out.write_text(json.dumps({
        "latency_us": lat.tolist(),
        "accepted": [first.counters["accepted"], last.counters["accepted"]] if first else None,
        "watchdog_trips": trips,  # while driving; the stop at the end of the run is not one
        "counters": growth(first.counters, last.counters) if first else None,
    }))


if __name__ == "__main__":
    main()
