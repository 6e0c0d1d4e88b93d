"""Glass to glass, stage by stage, on the video path of a running robot.

Every frame carries its capture time and, from homie's publisher, when JPEG encoding
started and ended (just before the put). Here adds when the sample arrived and when it
was decoded. With the pattern source the capture time is also drawn into the picture,
so the probe reads it back from the pixels: a check that the stamps are the picture's,
not merely the publisher's.

Stages (robot clock unless noted; the last two mix clocks, which agree on one host or
with NTP/PTP between hosts):
    capture -> encode start   (waiting for the encoder)
    encode start -> encoded   (JPEG)
    encoded -> received       (Zenoh and the link)
    received -> decoded       (here)
    capture -> decoded        (glass to glass)
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np
import zenoh

from homie_probe.latency import pct
from homie_probe.until import listen_until
from homie_common.video import ReceivedFrame, VideoReceiver
from homie_common.stamp import decode_pattern_stamp

STAGES = ("capture_to_encode_start", "encode_start_to_encoded", "encoded_to_received", "received_to_decoded",
          "glass_to_decoded")


@dataclass
class VideoProbe:
    """One row of stage times (ms) per frame; `report()` gives percentiles per stage."""

    rows: list[tuple[float, ...]] = field(default_factory=list)
    arrivals_ns: list[int] = field(default_factory=list)
    stamp_checked: int = 0
    stamp_mismatch: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def on_frame(self, f: ReceivedFrame) -> None:
        m = f.meta
        start = m.t_encode_start_ns or f.t_capture_ns
        encoded = m.t_encoded_ns or start
        row = (start - f.t_capture_ns, encoded - start, f.t_received_ns - encoded, f.t_decoded_ns - f.t_received_ns,
               f.t_decoded_ns - f.t_capture_ns)
        stamp = decode_pattern_stamp(f.image) if f.image is not None else None
        with self._lock:
            self.rows.append(tuple(v / 1e6 for v in row))
            self.arrivals_ns.append(f.t_received_ns)
            if stamp is not None:
                self.stamp_checked += 1
                if stamp[1] != f.t_capture_ns:  # the pattern draws the very time it reports
                    self.stamp_mismatch += 1

    def report(self, receiver: VideoReceiver, duration_s: float) -> dict:
        with self._lock:
            a = np.array(self.rows, dtype=float).reshape(-1, len(STAGES))
            arrivals = np.array(self.arrivals_ns, dtype=np.int64)
            checked, mismatch = self.stamp_checked, self.stamp_mismatch
        if a.shape[0] < 2:
            return {"frames": int(a.shape[0]), "error": "fewer than 2 frames: is homie-video running for this robot?"}
        gaps = np.diff(arrivals) / 1e6
        return {
            "frames": int(a.shape[0]),
            "fps": float((a.shape[0] - 1) / ((arrivals[-1] - arrivals[0]) / 1e9)),
            "duration_s": duration_s,
            "missed": receiver.missed,
            "corrupt": receiver.corrupt,
            "stages_ms": {name: pct(a[:, i]) for i, name in enumerate(STAGES)},
            "interarrival_ms": pct(gaps),
            "pattern_stamp": {"checked": checked, "mismatch": mismatch},
        }


def probe_video(session: zenoh.Session, robot: str, camera: str, duration_s: float,
                stop: threading.Event, count: int | None = None) -> tuple[VideoProbe, dict]:
    """Listen for `duration_s`, or until `count` frames have arrived."""
    probe = VideoProbe()
    receiver = VideoReceiver(session, robot, camera, decode=True, on_frame=probe.on_frame)
    try:
        waited = listen_until(stop, duration_s, count, lambda: len(probe.rows))
    finally:
        receiver.close()
    return probe, probe.report(receiver, waited)
