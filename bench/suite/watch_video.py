"""Runs on the cockpit side: receives the FPV stream for a while and writes its figures.

    python bench/suite/watch_video.py ZENOH_CONFIG SECONDS OUT [ROBOT] [CAMERA]

Glass to glass here is capture (the video service's clock) to decoded (ours): exact on
one host, as in the suite's namespaces.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from homie_common.session import ZenohOptions, open_session


def main() -> None:
    from homie_common.video import VideoReceiver

    cfg, seconds, out = Path(sys.argv[1]), float(sys.argv[2]), Path(sys.argv[3])
    robot = sys.argv[4] if len(sys.argv) > 4 else "g1a"
    camera = sys.argv[5] if len(sys.argv) > 5 else "head"
    g2g, seen = [], set()
    with open_session(ZenohOptions(config_file=cfg)) as session:
        rx = VideoReceiver(session, robot, camera)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            f = rx.latest()
            if f is not None and f.seq not in seen:
                seen.add(f.seq)
                g2g.append((f.t_decoded_ns - f.t_capture_ns) / 1e6)
            time.sleep(0.002)
        fps, corrupt = rx.fps(), rx.corrupt
        rx.close()
    g = np.array(g2g)
    out.write_text(json.dumps({
        "frames": int(g.size), "fps": fps, "corrupt": corrupt,
        "glass_to_decoded_ms": {"p50": float(np.percentile(g, 50)), "p95": float(np.percentile(g, 95))} if g.size else {},
    }))


if __name__ == "__main__":
    main()
