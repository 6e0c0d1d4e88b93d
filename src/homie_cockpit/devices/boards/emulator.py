"""Glove and pedal boards on pseudo-terminals, streaming the exact frames a real board sends.

Each board gets its own pty (and, if asked, a stable symlink to it, as udev's
`/dev/serial/by-id` gives a real board, so a host can reopen it after the emulator
restarts). One thread serves all boards: every board's frames leave on an absolute
schedule at its rate, with its values taken from a payload function of time (the motion
script). For robustness tests a board can flip one bit in every Nth frame and insert
garbage (fake sync bytes included) before every Mth.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import random
import select
import signal
import threading
import time
import tty
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from homie_cockpit.devices.boards import framing
from homie_cockpit.devices.child import ForkedChild, die_with_parent

Payload = Callable[[float], Sequence[int]]


@dataclass(frozen=True)
class BoardSpec:
    name: str
    frame_type: int
    rate_hz: float
    payload: Payload
    link: str | None = None  # also make this path a symlink to the pty
    flip_every: int = 0  # flip one random bit in every Nth frame (0: never)
    garbage_every: int = 0  # write random bytes, fake syncs included, before every Mth frame
    seed: int = 0


class _Board:
    def __init__(self, spec: BoardSpec) -> None:
        self.spec = spec
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        fl = fcntl.fcntl(self.master, fcntl.F_GETFL)
        fcntl.fcntl(self.master, fcntl.F_SETFL, fl | os.O_NONBLOCK)
        self.pty_path = os.ttyname(self.slave)
        if spec.link:
            tmp = f"{spec.link}.tmp{os.getpid()}"
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            os.symlink(self.pty_path, tmp)
            os.replace(tmp, spec.link)
        self.seq = 0
        self.sent = self.flipped = self.garbage = self.overflows = 0
        self.rng = random.Random(spec.seed)
        self.period = 1.0 / spec.rate_hz
        self.next_t = 0.0
        self.paused = False  # a hung board: the port stays, nothing comes

    @property
    def path(self) -> str:
        return self.spec.link or self.pty_path

    def frame(self, t: float) -> bytes:
        s = self.spec
        data = framing.encode(s.frame_type, self.seq, [int(v) & 0xFFFF for v in s.payload(t)])
        self.seq = (self.seq + 1) & 0xFF
        self.sent += 1
        out = b""
        if s.garbage_every and self.sent % s.garbage_every == 0:
            junk = bytes(self.rng.randrange(256) for _ in range(self.rng.randrange(1, 12)))
            out += junk[:3] + framing.SYNC + junk[3:]  # a fake sync, so the decoder has to reject it
            self.garbage += 1
        if s.flip_every and self.sent % s.flip_every == 0:
            buf = bytearray(data)
            bit = self.rng.randrange(len(buf) * 8)
            buf[bit // 8] ^= 1 << (bit % 8)
            data = bytes(buf)
            self.flipped += 1
        return out + data

    def write(self, data: bytes) -> None:
        try:
            if os.write(self.master, data) < len(data):
                self.overflows += 1  # the rest did not fit: the host sees a cut frame
        except (BlockingIOError, OSError):
            self.overflows += 1  # nobody reading and the pty's buffer full: a UART drops them too

    def drain_input(self) -> None:
        with contextlib.suppress(BlockingIOError, OSError):
            os.read(self.master, 4096)

    def close(self) -> None:
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        if self.spec.link:
            with contextlib.suppress(OSError):
                if os.readlink(self.spec.link) == self.pty_path:
                    os.unlink(self.spec.link)


class BoardEmulator:
    """Boards on ptys. `open()` then `start()` (a thread) or `run()` (blocks until `stop()`); the ptys close when it ends."""

    def __init__(self, specs: Sequence[BoardSpec]) -> None:
        self.specs = tuple(specs)
        self.boards: list[_Board] = []
        self.t0 = time.monotonic()
        self._stop = threading.Event()
        self._wake_r, self._wake_w = os.pipe()
        self._thread: threading.Thread | None = None
        self._running = False

    def open(self) -> BoardEmulator:
        if not self.boards:
            self.boards = [_Board(s) for s in self.specs]
        return self

    def paths(self) -> dict[str, str]:
        return {b.spec.name: b.path for b in self.boards}

    def board(self, name: str) -> _Board:
        return next(b for b in self.boards if b.spec.name == name)

    def pause(self, name: str, paused: bool = True) -> None:
        self.board(name).paused = paused

    def start(self) -> BoardEmulator:
        self.open()
        self._thread = threading.Thread(target=self.run, name="board-emu", daemon=True)
        self._thread.start()
        return self

    def run(self) -> None:
        self.open()
        self.t0 = time.monotonic()
        for b in self.boards:
            b.next_t = self.t0
        masters = [b.master for b in self.boards]
        self._running = True
        try:
            self._serve(masters)
        finally:
            self._running = False
            self.close()

    def _serve(self, masters: list[int]) -> None:
        while not self._stop.is_set() and self.boards:
            now = time.monotonic()
            for b in self.boards:
                if now >= b.next_t:
                    if not b.paused:
                        b.write(b.frame(now - self.t0))
                    b.next_t += b.period
                    if b.next_t < now - b.period:  # far behind (suspended): skip, never burst
                        b.next_t = now + b.period
            wait = max(0.0, min(b.next_t for b in self.boards) - time.monotonic())
            with contextlib.suppress(OSError, ValueError):
                ready, _, _ = select.select([*masters, self._wake_r], [], [], wait)
                for b in self.boards:
                    if b.master in ready:
                        b.drain_input()  # whatever the host writes (nothing, usually) is ignored

    def stop(self) -> None:
        self._stop.set()
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"x")
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
            self._thread = None
        if not self._running:  # else run() closes the ptys as it returns (stop() from a signal handler)
            self.close()

    def close(self) -> None:
        for b in self.boards:
            b.close()
        self.boards = []

    def __enter__(self) -> BoardEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


class ForkedEmulator(ForkedChild):
    """Any emulator in its own forked process, so it never waits on the host's GIL.

    `factory()` runs in the child and returns an object with `open()`, `run()`, `stop()`,
    `close()` and `paths()`; the child sends the paths back once its ptys exist. Closures
    travel by fork, so a lambda motion is fine.
    """

    def __init__(self, factory: Callable[[], object]) -> None:
        self.factory = factory
        self.paths: dict[str, str] = {}

    def _target(self, conn) -> None:
        _child(self.factory, conn)

    def _ready(self, message) -> None:
        self.paths = message


def _child(factory: Callable[[], object], conn) -> None:
    die_with_parent()
    emu = factory()
    emu.open()
    signal.signal(signal.SIGTERM, lambda *_: emu.stop())
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when we stop
    conn.send(emu.paths())
    try:
        emu.run()
    finally:
        emu.close()
