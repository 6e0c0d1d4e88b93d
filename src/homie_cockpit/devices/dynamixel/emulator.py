"""A chain of XL330 servos on a pseudo-terminal, speaking DYNAMIXEL Protocol 2.0 byte for byte.

The host side opens the pty's slave path (`/dev/pts/N`, or a stable symlink as udev's
`/dev/serial/by-id` gives a real U2D2) with the real SDK; the emulator reads instructions
from the master and answers as the servos would: Ping (unicast and broadcast, replies in
ID order), Read, Write (with the control table's access rules), Sync Read, Fast Sync Read
(one combined, unstuffed reply with running CRCs), Bulk Read, Sync Write, Reboot, and
status errors. What it cannot know from bytes alone it takes from the pty:

- baud: a servo answers only when the line's termios baud equals its own Baud Rate
  register (addr 8), so a host at the wrong baud meets silence, as on a real bus;
- time: with a `WireConfig`, replies are delayed by bytes·10/baud, each servo's Return
  Delay Time and the USB latency timer (`wire.schedule`), so read rates mean something.

Positions come from a motion (`motion.Motion`): a callable t -> raw counts per servo.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import select
import signal
import struct
import termios
import threading
import time
import tty
from collections.abc import Sequence
from dataclasses import dataclass, field

from homie_cockpit.devices.child import ForkedChild, die_with_parent
from homie_cockpit.devices.dynamixel import control_table as ct
from homie_cockpit.devices.dynamixel import protocol as p
from homie_cockpit.devices.dynamixel.motion import Motion, fixed_counts
from homie_cockpit.devices.dynamixel.wire import Segment, WireConfig, schedule

FAST_SYNC_MIN_FIRMWARE = 46  # X330 firmware that first answers Fast Sync Read

_SPEED_TO_BAUD: dict[int, int] = {
    getattr(termios, f"B{b}"): b
    for b in (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600,
              1000000, 1152000, 1500000, 2000000, 2500000, 3000000, 3500000, 4000000)
    if hasattr(termios, f"B{b}")
}


@dataclass(frozen=True)
class ServoConfig:
    """One emulated servo. `silent` servos never answer (a dead or unplugged one)."""

    dxl_id: int
    baud: int = 1_000_000
    return_delay_us: int = 0  # factory default is 500; homie's setup writes 0
    firmware: int = 52
    silent: bool = False


@dataclass(frozen=True)
class EmulatorConfig:
    servos: tuple[ServoConfig, ...] = field(default_factory=lambda: chain_of(14))
    wire: WireConfig | None = None  # None: answer at once (pure SDK + pty cost)
    check_baud: bool = True  # False: answer whatever baud the host set
    link: str | None = None  # make this path a symlink to the pty

    @classmethod
    def chain(cls, n: int = 14, first_id: int = 1, *, baud: int = 1_000_000, return_delay_us: int = 0,
              firmware: int = 52, silent: Sequence[int] = (), **kw) -> EmulatorConfig:
        return cls(servos=chain_of(n, first_id, baud=baud, return_delay_us=return_delay_us,
                                   firmware=firmware, silent=silent), **kw)


def chain_of(n: int = 14, first_id: int = 1, *, baud: int = 1_000_000, return_delay_us: int = 0,
             firmware: int = 52, silent: Sequence[int] = ()) -> tuple[ServoConfig, ...]:
    return tuple(
        ServoConfig(i, baud, return_delay_us, firmware, i in silent) for i in range(first_id, first_id + n)
    )


class EmulatedServo:
    """A servo's memory plus the few facts that are not in it (its place in the motion)."""

    def __init__(self, cfg: ServoConfig, index: int) -> None:
        if cfg.baud not in ct.BAUD_TO_CODE:
            raise ValueError(f"servo {cfg.dxl_id}: {cfg.baud} is not an XL330 baud ({sorted(ct.BAUD_TO_CODE)})")
        self.index = index
        self.silent = cfg.silent
        self.table = ct.ControlTable(
            id=cfg.dxl_id, baud_rate=ct.BAUD_TO_CODE[cfg.baud],
            return_delay_time=min(254, cfg.return_delay_us // 2), firmware_version=cfg.firmware,
        )

    @property
    def dxl_id(self) -> int:
        return self.table.mem[ct.ADDR_ID]

    @property
    def baud(self) -> int:
        return ct.BAUD_CODES[self.table.mem[ct.ADDR_BAUD_RATE]]

    @property
    def delay_s(self) -> float:
        return self.table.mem[ct.ADDR_RETURN_DELAY_TIME] * 2e-6

    @property
    def status_level(self) -> int:
        return self.table.mem[ct.ADDR_STATUS_RETURN_LEVEL]

    @property
    def firmware(self) -> int:
        return self.table.mem[ct.ADDR_FIRMWARE_VERSION]


class ServoChainEmulator:
    """The servos of one bus behind one pty. `start()` serves from a thread, `run()` blocks."""

    def __init__(self, config: EmulatorConfig | None = None, motion: Motion | None = None) -> None:
        self.config = config or EmulatorConfig()
        ids = [s.dxl_id for s in self.config.servos]
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate servo IDs in {ids}")
        self.servos = [EmulatedServo(c, i) for i, c in enumerate(self.config.servos)]
        self.motion: Motion = motion or fixed_counts([2048] * len(self.servos))
        self.t0 = time.monotonic()
        self.instructions = 0  # packets seen on the bus, for tests and demos
        self._master = self._slave = -1
        self._path = ""
        self._wake_r, self._wake_w = os.pipe()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()  # guards servos/motion against changes from other threads
        self._sampled: tuple[Sequence[int], int] | None = None

    # ---- the pty -------------------------------------------------------------------
    @property
    def path(self) -> str:
        """What a host opens: the symlink if one was asked for, else /dev/pts/N."""
        return self.config.link or self._path

    @property
    def pty_path(self) -> str:
        return self._path

    def open(self) -> ServoChainEmulator:
        if self._master >= 0:
            return self
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no CR/LF translation, no ^C handling
        # Keep the slave open ourselves so the master never reads EIO between host opens.
        fl = fcntl.fcntl(self._master, fcntl.F_GETFL)
        fcntl.fcntl(self._master, fcntl.F_SETFL, fl | os.O_NONBLOCK)
        self._path = os.ttyname(self._slave)
        if self.config.link:
            tmp = f"{self.config.link}.tmp{os.getpid()}"
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            os.symlink(self._path, tmp)
            os.replace(tmp, self.config.link)
        return self

    def line_baud(self) -> int | None:
        """The baud the host set on the pty (termios is shared by both ends), None if unknown."""
        try:
            return _SPEED_TO_BAUD.get(termios.tcgetattr(self._master)[5])
        except termios.error:
            return None

    # ---- control from tests and demos ------------------------------------------------
    def set_motion(self, motion: Motion) -> None:
        with self._lock:
            self.motion = motion

    def set_silent(self, dxl_id: int, silent: bool = True) -> None:
        with self._lock:
            self._servo(dxl_id).silent = silent

    def servo(self, dxl_id: int) -> EmulatedServo:
        return self._servo(dxl_id)

    def _servo(self, dxl_id: int) -> EmulatedServo:
        for s in self.servos:
            if s.dxl_id == dxl_id:
                return s
        raise KeyError(f"no emulated servo with ID {dxl_id}")

    # ---- serving -----------------------------------------------------------------------
    def start(self) -> ServoChainEmulator:
        self.open()
        self._thread = threading.Thread(target=self._serve, name=f"dxl-emu {self._path}", daemon=True)
        self._thread.start()
        return self

    def run(self) -> None:
        self.open()
        self._serve()

    def stop(self) -> None:
        """Stop serving and close the pty (a host holding it open then reads EIO: bus lost)."""
        self._stop.set()
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"x")
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
            self._thread = None
        self.close()

    def close(self) -> None:
        for fd in (self._master, self._slave):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = -1
        if self.config.link:
            with contextlib.suppress(OSError):
                if os.readlink(self.config.link) == self._path:
                    os.unlink(self.config.link)

    def __enter__(self) -> ServoChainEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _serve(self) -> None:
        _tight_timer_slack()
        parser = p.PacketParser()
        pending: list[tuple[float, bytes]] = []
        wire = self.config.wire
        while not self._stop.is_set():
            timeout = 0.2 if not pending else max(0.0, pending[0][0] - time.monotonic())
            try:
                ready, _, _ = select.select([self._master, self._wake_r], [], [], timeout)
            except (OSError, ValueError):
                return
            if self._master in ready:
                try:
                    data = os.read(self._master, 4096)
                except OSError as e:
                    if e.errno in (errno.EAGAIN, errno.EIO):
                        data = b""
                    else:
                        return
                t_arrival = time.monotonic()
                for pkt in parser.feed(data):
                    replies = self.handle(pkt)
                    if not replies:
                        continue
                    # A new instruction on a half-duplex bus cuts off whatever was still being sent.
                    baud = self.line_baud() or 1_000_000
                    if wire is None:
                        pending = [(t_arrival, b"".join(s.data for s in replies))]
                    else:
                        pending = schedule(wire, baud, t_arrival, pkt.wire_len, replies, self.t0)
            now = time.monotonic()
            while pending and pending[0][0] <= now:
                _, chunk = pending.pop(0)
                with contextlib.suppress(BlockingIOError, OSError):  # nobody reading: bytes are lost
                    os.write(self._master, chunk)

    # ---- the servos' side of the protocol ---------------------------------------------------
    def handle(self, pkt: p.Packet) -> list[Segment]:
        """The reply segments (one per answering servo, in bus order) to one instruction."""
        with self._lock:
            self._sampled = None  # every servo samples the motion once, when the instruction arrives
            baud = self.line_baud()
            live = [s for s in self.servos if not s.silent and (not self.config.check_baud or s.baud == baud)]
            if pkt.dxl_id == p.BROADCAST_ID:
                out = self._broadcast(pkt, live)
            else:
                out = [seg for s in live if s.dxl_id == pkt.dxl_id for seg in self._unicast(s, pkt)]
            self.instructions += 1
            return out

    def _refresh(self, s: EmulatedServo) -> None:
        """Put the motion's counts into Present Position and tick the clock.

        The motion is evaluated once per instruction: all servos hear it at the same moment.
        """
        if self._sampled is None:
            t = time.monotonic() - self.t0
            self._sampled = (self.motion(t), int(t * 1000) % 32768)
        counts, tick = self._sampled
        s.table.set("present_position", int(counts[s.index]))
        s.table.set("realtime_tick", tick)

    def _read(self, s: EmulatedServo, addr: int, length: int) -> tuple[int, bytes]:
        """(error, data); on an error the data is zeros, so the SDK's readNByte never indexes short."""
        if addr < ct.ADDR_PRESENT_POSITION + 4 and addr + length > ct.ADDR_REALTIME_TICK:
            self._refresh(s)
        err, data = s.table.read(addr, length)
        return (err, data) if not err else (err, bytes(max(0, min(length, p.MAX_LENGTH - 16))))

    @staticmethod
    def _status(s: EmulatedServo, error: int, params: bytes = b"", dxl_id: int | None = None) -> Segment:
        return Segment(p.status(s.dxl_id if dxl_id is None else dxl_id, error, params), s.delay_s)

    def _unicast(self, s: EmulatedServo, pkt: p.Packet) -> list[Segment]:
        level = s.status_level
        if not pkt.crc_ok:
            return [self._status(s, p.ERR_CRC)] if level >= 1 else []
        inst, prm = pkt.inst, pkt.params
        if inst == p.PING:
            model = s.table.get("model_number")
            return [self._status(s, p.ERR_NONE, struct.pack("<HB", model, s.firmware))]
        if inst == p.READ:
            if level < 1:
                return []
            if len(prm) != 4:
                return [self._status(s, p.ERR_DATA_LENGTH)]
            addr, length = struct.unpack("<HH", prm)
            err, data = self._read(s, addr, length)
            return [self._status(s, err, data)]
        if inst == p.WRITE:
            old_id = s.dxl_id  # a servo whose ID was just written still answers as its old self
            err = s.table.write(struct.unpack_from("<H", prm)[0], prm[2:]) if len(prm) >= 3 else p.ERR_DATA_LENGTH
            return [self._status(s, err, dxl_id=old_id)] if level >= 2 else []
        if inst == p.REBOOT:
            return [self._status(s, p.ERR_NONE)] if level >= 2 else []
        return [self._status(s, p.ERR_INSTRUCTION)] if level >= 2 else []

    def _broadcast(self, pkt: p.Packet, live: list[EmulatedServo]) -> list[Segment]:
        if not pkt.crc_ok:
            return []  # broadcasts never get a status, not even a CRC error
        inst, prm = pkt.inst, pkt.params
        by_id = {s.dxl_id: s for s in live}
        if inst == p.PING:
            return [seg for s in sorted(live, key=lambda s: s.dxl_id) for seg in self._unicast(s, pkt)]
        if inst in (p.SYNC_READ, p.FAST_SYNC_READ) and len(prm) >= 5:
            addr, length = struct.unpack_from("<HH", prm)
            ids = list(prm[4:])
            if inst == p.SYNC_READ:
                return [self._status(by_id[i], *self._read(by_id[i], addr, length))
                        for i in ids if i in by_id and by_id[i].status_level >= 1]
            return self._fast_sync_read(addr, length, ids, by_id)
        if inst == p.BULK_READ and len(prm) >= 5 and len(prm) % 5 == 0:
            out = []
            for k in range(0, len(prm), 5):
                i, addr, length = struct.unpack_from("<BHH", prm, k)
                if i in by_id and by_id[i].status_level >= 1:
                    out.append(self._status(by_id[i], *self._read(by_id[i], addr, length)))
            return out
        if inst == p.SYNC_WRITE and len(prm) >= 4:
            addr, length = struct.unpack_from("<HH", prm)
            for k in range(4, len(prm) - length, length + 1):
                s = by_id.get(prm[k])
                if s is not None:
                    s.table.write(addr, prm[k + 1 : k + 1 + length])
            return []
        if inst == p.WRITE and len(prm) >= 3:
            for s in live:
                s.table.write(struct.unpack_from("<H", prm)[0], prm[2:])
        return []

    def _fast_sync_read(self, addr: int, length: int, ids: list[int], by_id: dict[int, EmulatedServo]) -> list[Segment]:
        """One packet from all listed servos; a servo that is absent, silent or too old leaves a gap."""
        prefix = p.fast_sync_header(len(ids), length)
        out: list[Segment] = []
        for i in ids:
            s = by_id.get(i)
            if s is None or s.firmware < FAST_SYNC_MIN_FIRMWARE or s.status_level < 1:
                continue
            err, data = self._read(s, addr, length)
            head = prefix if not out else b""
            block = p.fast_sync_block(prefix, i, err, data)
            prefix += block
            out.append(Segment(head + block, s.delay_s))
        return out


def _tight_timer_slack() -> None:
    """Ask Linux for 1 µs timer slack on this thread, so timed replies leave on time."""
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(29, 1000, 0, 0, 0)  # PR_SET_TIMERSLACK, ns


class EmulatorProcess(ForkedChild):
    """The emulator in its own process (forked), so it never waits on the host's GIL.

    Benchmarks and demos use this: a real bus does not share a Python interpreter with
    its host. The motion travels by fork, so a lambda is fine.
    """

    def __init__(self, config: EmulatorConfig | None = None, motion: Motion | None = None) -> None:
        self.config = config or EmulatorConfig()
        self.motion = motion
        self.path = ""
        self.pty_path = ""
        self.t0 = 0.0

    def _target(self, conn) -> None:
        _serve_child(self.config, self.motion, conn)

    def _ready(self, message) -> None:
        self.path, self.pty_path, self.t0 = message


def _serve_child(config: EmulatorConfig, motion: Motion | None, conn) -> None:
    die_with_parent()  # a killed host must not leave the emulator running
    emu = ServoChainEmulator(config, motion).open()
    signal.signal(signal.SIGTERM, lambda *_: emu.stop())
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when we stop
    conn.send((emu.path, emu.pty_path, emu.t0))
    try:
        emu.run()
    finally:
        emu.close()

