"""Write every robot state as a JSON line to a file until SIGTERM (runs inside a netns).

    python tests/e2e/state_dump.py ENDPOINT ROBOT OUTFILE [ZENOH_CONFIG]
"""

from __future__ import annotations

import json
import signal
import sys
import threading
from pathlib import Path

from homie_common.keys import RobotKeys
from homie_common.session import ZenohOptions, open_session
from homie_common.state import RobotState


def main() -> None:
    endpoint, robot, out = sys.argv[1:4]
    cfg = Path(sys.argv[4]) if len(sys.argv) > 4 else None
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    lock = threading.Lock()
    with open(out, "w") as f, open_session(ZenohOptions(connect=[endpoint], config_file=cfg)) as s:

        def on_state(sample) -> None:
            st = RobotState.from_bytes(sample.payload.to_bytes())
            line = {
                "t_ns": st.t_ns, "mode": st.mode, "reason": st.reason, "holder": st.lease_holder,
                "counters": st.counters, "q_target": st.q_target.tolist(), "q": st.q.tolist(),
                "cmd": None if st.cmd is None else vars(st.cmd), "loop": st.loop,
            }
            with lock:
                f.write(json.dumps(line) + "\n")
                f.flush()

        sub = s.declare_subscriber(RobotKeys(robot).state, on_state)
        print("recording", flush=True)
        stop.wait()
        sub.undeclare()


if __name__ == "__main__":
    main()
