"""One board on one serial port: a reader thread that keeps the latest frame and its health.

The command sender must never wait on serial I/O, so the thread owns the port and the
sender only looks at `latest()`. A board is `healthy` while frames keep arriving (none
older than `stale_after_s`); a port that fails (unplugged: EIO, or the device node gone)
is closed, reported `lost` with the reason, and reopened every `reopen_every_s`, so a
board that comes back is used again without the operator doing anything.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import termios
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import serial

from homie_cockpit.devices.boards.framing import TYPE_LEFT_GLOVE, TYPE_PEDALS, TYPE_RIGHT_GLOVE, Frame, FrameDecoder

log = logging.getLogger("homie.cockpit.boards")

DEFAULT_BAUD = 921_600  # docs/devices.md §4.2: a glove at 300 Hz loads it 12 %
TYPE_NAMES = {TYPE_LEFT_GLOVE: "left glove", TYPE_RIGHT_GLOVE: "right glove", TYPE_PEDALS: "pedal box"}


@dataclass(frozen=True)
class BoardConfig:
    port: str
    name: str = "board"
    baud: int = DEFAULT_BAUD
    lengths: tuple[tuple[int, int], ...] = ()  # (frame type, payload length) this board sends
    stale_after_s: float = 0.1
    reopen_every_s: float = 0.5
    read_timeout_s: float = 0.05
    noise_alarm_bytes: int = 2000  # this many bytes with no good frame: say the line looks wrong


class RateWindow:
    """Events per second over the last `window_s`, safe to read from another thread."""

    def __init__(self, window_s: float = 1.0, maxlen: int = 4096) -> None:
        self.window_s = window_s
        self._t: collections.deque[float] = collections.deque(maxlen=maxlen)
        self._lock = threading.Lock()

    def tick(self, t: float) -> None:
        with self._lock:
            self._t.append(t)

    def rate(self, now: float | None = None) -> float:
        now = time.monotonic() if now is None else now
        with self._lock:
            ts = [t for t in self._t if t >= now - self.window_s]
        if len(ts) < 2:
            return 0.0
        return (len(ts) - 1) / max(ts[-1] - ts[0], 1e-9)


FrameHandler = Callable[[Frame, float], None]


class BoardReader:
    """`start()`, then `latest()` / `healthy()` / `status()` from any thread, then `stop()`.

    `on_frame(frame, t)` runs on the reader thread for every good frame (filters that must
    see every sample, like the pedals' debounce, live there).
    """

    def __init__(self, config: BoardConfig, on_frame: FrameHandler | None = None) -> None:
        self.config = config
        self.on_frame = on_frame
        self.decoder = FrameDecoder(dict(config.lengths))
        self.expected_types = {t for t, _ in config.lengths}
        self.foreign_frames = 0  # good frames of a type this board should not send (ports swapped?)
        self.rate = RateWindow()
        self.opens = 0
        self.losses = 0
        self.state = "opening"  # opening, ok, lost
        self.error: str | None = None
        self._latest: dict[int, tuple[Frame, float]] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.first_frame = threading.Event()

    # ---- from any thread -------------------------------------------------------------
    def start(self) -> BoardReader:
        self._thread = threading.Thread(target=self._run, name=f"board {self.config.name}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def latest(self, frame_type: int | None = None) -> tuple[Frame, float] | None:
        """The newest good frame (of `frame_type`, or of any type) and its arrival time."""
        with self._lock:
            if frame_type is not None:
                return self._latest.get(frame_type)
            return max(self._latest.values(), key=lambda x: x[1], default=None)

    def age(self, now: float | None = None) -> float:
        got = self.latest()
        return float("inf") if got is None else (time.monotonic() if now is None else now) - got[1]

    def healthy(self, now: float | None = None) -> bool:
        return self.state == "ok" and self.age(now) <= self.config.stale_after_s

    def status(self) -> dict:
        now = time.monotonic()
        got = self.latest()
        age = self.age(now)
        state = self.state if self.state != "ok" or age <= self.config.stale_after_s else "stale"
        return {
            "name": self.config.name,
            "port": self.config.port,
            "state": state,
            "healthy": state == "ok",
            "error": self.error,
            "rate_hz": round(self.rate.rate(now), 1),
            "age_ms": None if got is None else round(age * 1e3, 1),
            "opens": self.opens,
            "losses": self.losses,
            "foreign_frames": self.foreign_frames,
            "decoder": self.decoder.stats.as_dict(),
        }

    # ---- the reader thread -------------------------------------------------------------
    def _run(self) -> None:
        c = self.config
        while not self._stop.is_set():
            try:
                port = serial.Serial(c.port, c.baud, timeout=c.read_timeout_s)
            except (serial.SerialException, OSError, ValueError) as e:
                self._lost(f"cannot open {c.port}: {e}")
                self._stop.wait(c.reopen_every_s)
                continue
            self.opens += 1
            with contextlib.suppress(serial.SerialException, OSError, termios.error):  # tcflush on a gone device
                port.reset_input_buffer()  # bytes queued while nobody read are old news
            self.decoder.reset()
            if self.state != "ok":
                log.info("%s: reading %s at %d baud", c.name, c.port, c.baud)
            self.state, self.error = "ok", None
            try:
                self._read(port)
            except (serial.SerialException, OSError, termios.error) as e:
                self._lost(f"{c.port}: {e}")
            finally:
                with contextlib.suppress(Exception):
                    port.close()
            self._stop.wait(c.reopen_every_s if self.state == "lost" else 0.0)

    def _read(self, port: serial.Serial) -> None:
        unframed = 0  # bytes since the last good frame
        while not self._stop.is_set():
            data = port.read(max(1, port.in_waiting))
            if not data:
                continue
            t = time.monotonic()
            frames = self.decoder.feed(data)
            unframed = 0 if frames else unframed + len(data)
            if unframed >= self.config.noise_alarm_bytes and self.error is None:
                self.error = (f"{unframed} bytes and no valid frame on {self.config.port}: wrong baud (reading at "
                              f"{self.config.baud}), a noisy line, or not a homie board")
                log.warning("%s: %s", self.config.name, self.error)
            elif frames and self.error and "no valid frame" in self.error:
                self.error = None
            for frame in frames:
                if self.expected_types and frame.type not in self.expected_types:
                    self._foreign(frame)
                    continue
                with self._lock:
                    self._latest[frame.type] = (frame, t)
                self.rate.tick(t)
                if self.on_frame is not None:
                    self.on_frame(frame, t)
                self.first_frame.set()

    def _foreign(self, frame: Frame) -> None:
        self.foreign_frames += 1
        if self.foreign_frames == 1 or self.foreign_frames % 1000 == 0:
            what = TYPE_NAMES.get(frame.type, f"type 0x{frame.type:02x}")
            self.error = f"{self.config.port} sends {what} frames, not {self.config.name} ones: ports swapped?"
            log.warning("%s: %s", self.config.name, self.error)

    def _lost(self, why: str) -> None:
        if self.state != "lost":
            log.warning("%s lost: %s (reopening every %g s)", self.config.name, why, self.config.reopen_every_s)
            self.losses += 1
        self.state, self.error = "lost", why
