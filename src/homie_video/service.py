"""The video service: capture at a fixed rate, encode the newest frame, publish it.

Two threads, so a slow encoder never slows capture and a slow camera never blocks
shutdown: the capture thread runs the source on a `RateLoop` at `fps` (and owns the
source, because an EGL context belongs to the thread that made it), and the encode
thread takes whatever frame is newest. Nothing queues: a frame the encoder could not get
to is replaced and counted. A source that does not need continuous reading is not read
at all while nobody subscribes; while someone does, a tick it has nothing new for asks it
again every few ms until the next tick, so its own jitter does not cost a frame.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

import numpy as np
import zenoh

from homie_common.keys import RobotKeys
from homie_common.rate import RateLoop
from homie_common.session import ShutdownSignal
from homie_video.capture import LatestFrame, ReopeningSource
from homie_video.config import VideoConfig
from homie_video.publisher import FramePublisher
from homie_video.sources.base import CameraSource, SourceError

log = logging.getLogger("homie.video")
JOIN_S = 0.8  # per thread at shutdown; the process exits within 2 s of SIGTERM
POLL_S = 0.002  # an on-demand source with nothing new asks again this often until the next tick


def percentiles_ms(samples_ns, qs=(50, 95)) -> dict[str, float]:
    if not samples_ns:
        return {}
    a = np.asarray(samples_ns, dtype=np.float64) / 1e6
    return {f"p{q}": float(np.percentile(a, q)) for q in qs}


@dataclass
class CaptureStats:
    captured: int = 0
    skipped_unwatched: int = 0  # captured (continuous source) while nobody subscribed: not encoded
    empty_reads: int = 0  # ticks the source had no new frame for (a sim source: no newer robot state yet)
    encode_errors: int = 0


class VideoService:
    def __init__(
        self, cfg: VideoConfig, source: CameraSource, session: zenoh.Session, shutdown: ShutdownSignal,
        status_every_s: float = 10.0,
    ) -> None:
        self.cfg = cfg
        self.source = ReopeningSource(source, cfg.retry_s)
        self.shutdown = shutdown
        self.key = RobotKeys(cfg.robot).video(cfg.camera)
        self.publisher = FramePublisher(session, self.key, cfg.camera, cfg.quality)
        # Found by `homie-cockpit robots`: which cameras each robot has, while they publish.
        self._token = session.liveliness().declare_token(RobotKeys(cfg.robot).alive("video", cfg.camera))
        self.mailbox = LatestFrame()
        self.stats = CaptureStats()
        self.error: SourceError | None = None
        self.status_every_s = status_every_s
        self._loop = RateLoop(cfg.fps, stop=shutdown.event)
        self._read_ns: list[int] = []
        self._t0 = time.monotonic()

    # ---- threads --------------------------------------------------------------------
    def _capture(self) -> None:
        src, pub = self.source, self.publisher
        try:
            while self._loop.wait():
                if not (src.continuous or pub.watched):
                    continue
                t = time.perf_counter_ns()
                frame = src.read() if src.continuous else self._read_before_next_tick()
                if frame is None:
                    self.stats.empty_reads += 1
                    continue
                if len(self._read_ns) < 100_000:
                    self._read_ns.append(time.perf_counter_ns() - t)
                self.stats.captured += 1
                self.mailbox.put(frame)
        except SourceError as exc:
            self.error = exc
            self.shutdown.set()
        except Exception:
            log.exception("capture loop failed")
            self.shutdown.set()
        finally:
            try:
                src.close()
            except Exception:
                log.exception("closing the %s source failed", src.source.name)

    def _read_before_next_tick(self):
        """An on-demand source (the simulator's camera) has a frame only once a newer robot state came; the
        states come at their own rate and jitter, so one that lands just after the tick is still this
        tick's frame rather than a lost one."""
        due = self._loop.next_ns
        while (frame := self.source.read()) is None:
            if due is None or time.monotonic_ns() + POLL_S * 1e9 >= due or self.shutdown.wait(POLL_S):
                return None
        return frame

    def _encode(self) -> None:
        pub = self.publisher
        while not self.shutdown.is_set():
            frame = self.mailbox.take(timeout=0.1)
            if frame is None:
                continue
            if not pub.watched:
                self.stats.skipped_unwatched += 1
                continue
            try:
                pub.publish(frame)
            except Exception as exc:  # one bad frame must not end the stream
                self.stats.encode_errors += 1
                if self.stats.encode_errors == 1:
                    log.warning("frame not published: %s (counting further ones silently)", exc)

    # ---- running --------------------------------------------------------------------
    def run(self) -> None:
        log.info(
            "publishing %s on %s: %dx%d at %g fps, JPEG quality %d",
            self.source.source.name, self.key, self.cfg.width, self.cfg.height, self.cfg.fps, self.cfg.quality,
        )
        threads = [
            threading.Thread(target=self._capture, name="video-capture", daemon=True),
            threading.Thread(target=self._encode, name="video-encode", daemon=True),
        ]
        for t in threads:
            t.start()
        try:
            while not self.shutdown.wait(self.status_every_s):
                log.info(self.status_line())
        finally:
            self.shutdown.set()
            self.mailbox.wake()
            for t in threads:
                t.join(JOIN_S)
                if t.is_alive():
                    log.warning("%s did not stop within %g s; leaving it", t.name, JOIN_S)
            self.publisher.close()
            try:
                self._token.undeclare()
            except zenoh.ZError:
                pass  # the session is already closed

    def status_line(self) -> str:
        s, p = self.stats, self.publisher.stats
        dt = max(time.monotonic() - self._t0, 1e-9)
        enc = percentiles_ms(list(p.encode_ns))
        return (
            f"published {p.published} ({p.published / dt:.1f} fps), captured {s.captured}, "
            f"replaced before encoding {self.mailbox.replaced}, unwatched {s.skipped_unwatched}, "
            f"encode p50 {enc.get('p50', 0):.1f} ms, watched {self.publisher.watched}"
        )

    def summary(self) -> dict:
        s, p = self.stats, self.publisher.stats
        return {
            "source": self.source.source.name,
            "key": self.key,
            "size": [self.cfg.width, self.cfg.height],
            "fps_target": self.cfg.fps,
            "quality": self.cfg.quality,
            "duration_s": time.monotonic() - self._t0,
            "captured": s.captured,
            "published": p.published,
            "bytes": p.bytes,
            "replaced_before_encoding": self.mailbox.replaced,
            "skipped_unwatched": s.skipped_unwatched,
            "empty_reads": s.empty_reads,
            "encode_errors": s.encode_errors,
            "capture_overruns": self._loop.stats.overruns,
            "open_attempts": self.source.open_attempts,
            "source_failures": dict(self.source.failures),
            "read_ms": percentiles_ms(self._read_ns),
            "encode_ms": percentiles_ms(list(p.encode_ns)),
            "error": None if self.error is None else str(self.error),
        }
