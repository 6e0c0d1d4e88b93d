"""Every stream's rate, loss and jitter, seen by a passive subscriber.

Commands: loss from gaps in each source's sequence numbers; video: from the frame seq in
the attachment; state has no sequence, so only rate and jitter. Jitter is the spread of
inter-arrival times: p99 of |gap - median gap|.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import msgpack
import numpy as np
import zenoh

from homie_common.keys import RobotKeys
from homie_common.packet import CommandPacket, decode
from homie_probe.until import listen_until


@dataclass
class Stream:
    arrivals: list[int] = field(default_factory=list)
    seqs: list[int] = field(default_factory=list)
    bad: int = 0

    def report(self, duration_s: float) -> dict:
        t = np.array(self.arrivals, dtype=np.int64)
        out: dict = {"messages": int(t.size), "rate_hz": t.size / duration_s, "bad": self.bad}
        if t.size > 2:
            gaps = np.diff(t) / 1e6
            med = float(np.median(gaps))
            out["gap_ms_median"] = med
            out["jitter_ms_p99"] = float(np.percentile(np.abs(gaps - med), 99))
        if len(self.seqs) > 1:
            s = np.array(self.seqs, dtype=np.int64)
            expected = int((s[-1] - s[0]) % (1 << 32)) + 1
            out["loss"] = max(0.0, 1.0 - len(set(self.seqs)) / expected)
        return out


class RateProbe:
    def __init__(self) -> None:
        self.cmd: dict[int, Stream] = {}
        self.state = Stream()
        self.video: dict[str, Stream] = {}
        self.lock = threading.Lock()

    def on_cmd(self, payload: bytes, t: int) -> None:
        p = decode(payload)
        with self.lock:
            if not isinstance(p, CommandPacket):
                self.cmd.setdefault(-1, Stream()).bad += 1
                return
            st = self.cmd.setdefault(p.source_id, Stream())
            st.arrivals.append(t)
            st.seqs.append(p.seq)

    def command_count(self) -> int:
        with self.lock:
            return sum(len(st.arrivals) for st in self.cmd.values())

    def streams(self) -> dict[str, Stream]:
        """Every stream by a display name, for plots."""
        with self.lock:
            out = {f"cmd {k}": v for k, v in self.cmd.items() if k >= 0}
            out["state"] = self.state
            out.update({f"video {k}": v for k, v in self.video.items()})
            return out

    def on_state(self, t: int) -> None:
        with self.lock:
            self.state.arrivals.append(t)

    def on_video(self, camera: str, attachment: bytes | None, t: int) -> None:
        with self.lock:
            st = self.video.setdefault(camera, Stream())
            st.arrivals.append(t)
            try:
                st.seqs.append(int(msgpack.unpackb(attachment)["seq"]))
            except Exception:
                st.bad += 1

    def report(self, duration_s: float) -> dict:
        with self.lock:
            return {
                "duration_s": duration_s,
                "cmd": {str(k): v.report(duration_s) for k, v in self.cmd.items()},
                "state": self.state.report(duration_s),
                "video": {k: v.report(duration_s) for k, v in self.video.items()},
            }


def probe_rates(session: zenoh.Session, robot: str, duration_s: float, stop: threading.Event,
                count: int | None = None) -> tuple[RateProbe, float]:
    """Listen for `duration_s`, or until `count` command packets arrived; returns the probe
    and the seconds it listened (what the rates are over)."""
    k = RobotKeys(robot)
    probe = RateProbe()
    subs = [
        session.declare_subscriber(k.cmd, lambda s: probe.on_cmd(s.payload.to_bytes(), time.time_ns())),
        session.declare_subscriber(k.state, lambda s: probe.on_state(time.time_ns())),
        session.declare_subscriber(
            f"{k.prefix}/video/*",
            lambda s: probe.on_video(
                str(s.key_expr).rsplit("/", 1)[-1], s.attachment.to_bytes() if s.attachment is not None else None,
                time.time_ns(),
            ),
        ),
    ]
    try:
        waited = listen_until(stop, duration_s, count, probe.command_count)
    finally:
        for s in subs:
            s.undeclare()
    return probe, waited
