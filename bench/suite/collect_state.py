"""Runs beside the robot (same host or namespace): pools the robot's per-packet latency
samples and its counters for a while, then writes one JSON file.

    python bench/suite/collect_state.py ENDPOINT ROBOT SECONDS OUT [ZENOH_CONFIG]
"""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

import numpy as np

from homie_common.keys import RobotKeys
from homie_common.session import ZenohOptions, open_session
from homie_common.state import RobotState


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

    with open_session(ZenohOptions(connect=[endpoint], config_file=cfg)) as session:
        sub = session.declare_subscriber(RobotKeys(robot).state, on_state)
        time.sleep(seconds)
        sub.undeclare()
    lat = np.concatenate(chunks) if chunks else np.zeros(0, dtype=np.int32)
    out.write_text(json.dumps({
        "latency_us": lat.tolist(),
        "accepted": [first.counters["accepted"], last.counters["accepted"]] if first else None,
        "watchdog_trips": trips,  # while driving; the stop at the end of the run is not one
    }))


if __name__ == "__main__":
    main()
