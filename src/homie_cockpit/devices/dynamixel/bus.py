"""One bus of the exoskeleton: a reader thread that owns its port and keeps the latest positions.

The SDK's port is not thread-safe (docs/devices.md §2.2), so exactly one thread touches it.
The thread reads Present Position of every servo in one group read (Fast Sync Read when
the SDK has it and every servo's firmware is new enough, else Sync Read), and when a read
fails it finds out why, so the error the operator sees is actionable:

- some servos silent: `ServoSilent`, naming their IDs and the bus;
- none answering: `WrongBaud`, with the baud they do answer at when a scan finds it;
- the device gone or failing I/O: `BusLost`; the thread reopens it every `reopen_every_s`.
"""

from __future__ import annotations

import collections
import logging
import os
import threading
import time
from dataclasses import dataclass
from typing import Literal

from dynamixel_sdk import COMM_RX_CORRUPT, COMM_SUCCESS, GroupSyncRead, PacketHandler

from homie_cockpit.devices.dynamixel import control_table as ct
from homie_cockpit.devices.dynamixel.angles import signed32
from homie_cockpit.devices.dynamixel.errors import BusLost, ExoError, ServoSilent, WrongBaud
from homie_cockpit.devices.dynamixel.port import (
    FTDI_DEFAULT_LATENCY_MS,
    PORT_ERRORS,
    WaitingPort,
    close_port,
    open_port,
    read_latency_timer,
)

log = logging.getLogger("homie.cockpit.exo")

Method = Literal["auto", "fast", "sync"]
SDK_HAS_FAST_SYNC_READ = hasattr(GroupSyncRead, "fastSyncRead")
FAST_SYNC_MIN_FIRMWARE = 46
SCAN_BAUDS = (1_000_000, 57_600, 4_000_000, 2_000_000, 3_000_000, 115_200, 9_600)  # XL330 rates, likeliest first
FAST_FAILURES_BEFORE_FALLBACK = 3
PERSISTENT_FAILURES = 5  # consecutive failed reads with every servo answering: report it


@dataclass(frozen=True)
class BusConfig:
    """One U2D2: its device path, the servo IDs on it and the arm joint (0..13) each drives."""

    port: str
    ids: tuple[int, ...]
    joints: tuple[int, ...]
    baud: int = 1_000_000
    latency_timer_ms: float | None = None  # None: the adapter's own (sysfs), or 16 ms if unknown
    serial: str | None = None  # the adapter's serial for the calibration key; None: ask USB


@dataclass(frozen=True)
class BusSample:
    counts: tuple[int, ...]  # signed Present Position, one per ID in config order
    t: float  # time.monotonic() when the read completed
    t_request: float = 0.0  # when its instruction went out: the servos sampled between the two


class BusReader:
    """Reads one bus in its own thread; `latest()` never blocks on the bus."""

    def __init__(self, cfg: BusConfig, method: Method = "auto", reopen_every_s: float = 0.5,
                 retry_every_s: float = 0.05, scan_bauds: bool = True) -> None:
        if len(cfg.ids) != len(cfg.joints):
            raise ValueError(f"bus {cfg.port}: {len(cfg.ids)} IDs but {len(cfg.joints)} joints")
        self.cfg = cfg
        self.method: Method = method
        self.reopen_every_s = reopen_every_s
        self.retry_every_s = retry_every_s
        self.scan_bauds = scan_bauds
        self.method_in_use: Literal["fast", "sync"] | None = None
        self.firmware: dict[int, int] = {}
        self.return_delay_us: dict[int, int] = {}
        self.reads = 0
        self.failures = 0
        self.first_result = threading.Event()  # set at the first sample or the first error
        self._ph = PacketHandler(2.0)
        self._port: WaitingPort | None = None
        self._group: GroupSyncRead | None = None
        self._fast_failures = 0
        self._consecutive_failures = 0
        self._lock = threading.Lock()
        self._sample: BusSample | None = None
        self._error: ExoError | None = None
        self._times: collections.deque[float] = collections.deque(maxlen=4096)
        self._rate_cache: tuple[float, float, float] | None = None  # (window, when, rate)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ---- what the rest of the cockpit sees ---------------------------------------------
    @property
    def name(self) -> str:
        return self.cfg.port

    def latest(self) -> tuple[BusSample | None, ExoError | None]:
        with self._lock:
            return self._sample, self._error

    def rate_hz(self, window_s: float = 1.0) -> float:
        """Full reads per second over the last `window_s`.

        Every `ExoArms.read()` asks, i.e. the sender at every tick, so the answer is kept
        for 20 ms: scanning a second of read times at 500 Hz cost the sender a tenth of a core.
        """
        now = time.monotonic()
        cached = self._rate_cache
        if cached is not None and cached[0] == window_s and now - cached[1] < 0.02:
            return cached[2]
        with self._lock:
            ts = [t for t in self._times if now - t <= window_s]
        rate = 0.0 if len(ts) < 2 or now - ts[-1] > window_s / 2 else (len(ts) - 1) / (ts[-1] - ts[0])
        self._rate_cache = (window_s, now, rate)
        return rate

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name=f"exo-bus {self.cfg.port}", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._drop_port()

    # ---- the thread ----------------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            if self._port is None:
                try:
                    self._connect()
                except ExoError as e:
                    self._fail(e)
                    self._stop.wait(self.reopen_every_s)
                    continue
            t_request = time.monotonic()
            try:
                counts = self._read_once()
                if counts is None:
                    self._failed_read()
                    continue
            except PORT_ERRORS as e:  # the device went away
                self._lost(e)
                continue
            now = time.monotonic()
            self._consecutive_failures = 0
            with self._lock:
                self._sample = BusSample(counts, now, t_request)
                self._error = None
                self._times.append(now)
                self.reads += 1
            self.first_result.set()

    def _failed_read(self) -> None:
        """Retry once, then ask every servo; a glitch alone never marks the bus as failed."""
        self.failures += 1
        self._consecutive_failures += 1
        self._settle()
        if self._consecutive_failures < 2:
            return
        err = self._diagnose()
        if err is None and self._consecutive_failures < PERSISTENT_FAILURES:
            return
        self._fail(err or ExoError(
            f"bus {self.cfg.port}: group reads keep failing although every servo answers a ping"))
        self._stop.wait(self.retry_every_s)

    def _settle(self) -> None:
        """Let late replies of a failed transaction arrive, then drop them.

        Otherwise a late status of servo 1 can be taken as the answer to the next ping of
        servo 1 (the SDK matches replies by ID only).
        """
        port = self._port
        if port is None:
            return
        time.sleep((2.0 * port.latency_timer_ms + 1.0) / 1000.0)
        port.clearPort()

    def _fail(self, e: ExoError) -> None:
        with self._lock:
            if str(e) != str(self._error) and self._sample is not None:  # before that, start() raises it
                log.warning("%s", e)
            self._error = e
        self.first_result.set()

    def _lost(self, e: BaseException) -> None:
        self._drop_port()
        self._fail(BusLost(f"bus {self.cfg.port} lost ({e}); reopening every {self.reopen_every_s:g} s"))
        self._stop.wait(self.reopen_every_s)

    def _drop_port(self) -> None:
        close_port(self._port)
        self._port = None
        self._group = None

    # ---- opening and probing ----------------------------------------------------------------
    def _open(self, baud: int) -> WaitingPort:
        lt = self.cfg.latency_timer_ms or read_latency_timer(self.cfg.port) or FTDI_DEFAULT_LATENCY_MS
        try:
            return open_port(self.cfg.port, baud, lt)
        except ValueError as e:
            raise ExoError(f"bus {self.cfg.port}: {e}") from None
        except OSError as e:
            raise BusLost(f"bus {self.cfg.port} cannot be opened ({e})") from None

    def _ping(self, port: WaitingPort, dxl_id: int, tries: int = 2) -> tuple[int, int]:
        """(model, result); a servo gets a second chance, as one ping can be lost to noise or load."""
        for _ in range(tries):
            model, res, _ = self._ph.ping(port, dxl_id)
            if res == COMM_SUCCESS:
                break
        return model, res

    def _ping_all(self, port: WaitingPort) -> tuple[dict[int, int], list[int]]:
        """({id: firmware} of servos that answered, IDs that did not)."""
        found, missing = {}, []
        for i in self.cfg.ids:
            model, res = self._ping(port, i)
            if res != COMM_SUCCESS:
                missing.append(i)
                continue
            if model != ct.MODEL_XL330_M288:
                log.warning("bus %s: servo %d is model %d, not an XL330-M288 (%d)", self.cfg.port, i, model, ct.MODEL_XL330_M288)
            found[i], self.return_delay_us[i] = self._identity(port, i)
        return found, missing

    def _identity(self, port: WaitingPort, dxl_id: int, tries: int = 2) -> tuple[int, int]:
        """(firmware version, Return Delay Time in µs) from addr 6..9 in one read.

        Firmware 0 (unreadable) keeps the bus on plain Sync Read.
        """
        for _ in range(tries):
            data, res, err = self._ph.readTxRx(port, dxl_id, ct.ADDR_FIRMWARE_VERSION, 4)
            if res == COMM_SUCCESS and not err and len(data) == 4:
                return data[0], 2 * data[ct.ADDR_RETURN_DELAY_TIME - ct.ADDR_FIRMWARE_VERSION]
        return 0, 0

    def _connect(self) -> None:
        if not os.path.exists(self.cfg.port):
            raise BusLost(f"bus {self.cfg.port}: no such device (unplugged?); retrying every {self.reopen_every_s:g} s")
        port = self._open(self.cfg.baud)
        try:
            found, missing = self._ping_all(port)
        except PORT_ERRORS as e:
            close_port(port)
            raise BusLost(f"bus {self.cfg.port} failed while probing ({e})") from None
        if not found:
            close_port(port)
            raise WrongBaud(self._no_answer_message())
        if missing:
            close_port(port)
            raise ServoSilent(self.cfg.port, missing, self.cfg.baud)
        self.firmware = found
        slow = sorted(i for i, us in self.return_delay_us.items() if us)
        if slow:
            log.warning("bus %s: servos %s have a Return Delay Time (%d µs on servo %d); run setup to set 0 for full rate",
                        self.cfg.port, slow, self.return_delay_us[slow[0]], slow[0])
        # The SDK's timeout leaves the servos' delays out; with a 1 ms latency timer they would not fit.
        port.extra_timeout_ms = sum(self.return_delay_us.values()) / 1000.0
        self._port = port
        self._choose_method()

    def _choose_method(self) -> None:
        old = [i for i, fw in self.firmware.items() if fw < FAST_SYNC_MIN_FIRMWARE]
        fast_ok = SDK_HAS_FAST_SYNC_READ and not old
        if self.method == "fast" and not fast_ok:
            why = "the installed dynamixel_sdk has no fastSyncRead" if not SDK_HAS_FAST_SYNC_READ else (
                f"servos {old} have firmware < v{FAST_SYNC_MIN_FIRMWARE}")
            log.warning("bus %s: Fast Sync Read unavailable (%s); using Sync Read", self.cfg.port, why)
        self.method_in_use = "fast" if self.method != "sync" and fast_ok else "sync"
        self._new_group()

    def _new_group(self) -> None:
        g = GroupSyncRead(self._port, self._ph, ct.ADDR_PRESENT_POSITION, ct.LEN_PRESENT_POSITION)
        for i in self.cfg.ids:
            g.addParam(i)
        self._group = g

    def _no_answer_message(self) -> str:
        msg = f"no servo answered at {self.cfg.baud} baud on {self.cfg.port}; wrong baud?"
        if not self.scan_bauds:
            return msg
        for baud in SCAN_BAUDS:
            if baud == self.cfg.baud:
                continue
            try:
                port = self._open(baud)
            except ExoError:
                return msg
            try:
                for i in self.cfg.ids[:2]:
                    _, res, _ = self._ph.ping(port, i)
                    if res == COMM_SUCCESS:
                        return f"{msg} (servo {i} answers at {baud} baud: use --baud {baud} or run setup)"
            except PORT_ERRORS:
                return msg
            finally:
                close_port(port)
        return msg + " (no answer at any XL330 baud either: check power and cabling)"

    # ---- reading ---------------------------------------------------------------------------------
    def _read_once(self) -> tuple[int, ...] | None:
        g = self._group
        if self.method_in_use == "fast":
            try:
                res = g.fastSyncRead()
            except (IndexError, KeyError, ValueError):  # SDK 4.1 indexes past a short combined packet
                res = COMM_RX_CORRUPT
            if res != COMM_SUCCESS:
                self._fast_failures += 1
                if self._fast_failures >= FAST_FAILURES_BEFORE_FALLBACK:
                    log.warning("bus %s: Fast Sync Read keeps failing; trying Sync Read", self.cfg.port)
                    self.method_in_use = "sync"
                return None
            self._fast_failures = 0
        else:
            res = g.txRxPacket()
            if res != COMM_SUCCESS:
                return None
        return tuple(signed32(g.getData(i, ct.ADDR_PRESENT_POSITION, ct.LEN_PRESENT_POSITION)) for i in self.cfg.ids)

    def _diagnose(self) -> ExoError | None:
        """Why the last group reads failed, found by pinging every servo; None if all answer."""
        if not os.path.exists(self.cfg.port):
            self._drop_port()
            return BusLost(f"bus {self.cfg.port} lost (device gone); reopening every {self.reopen_every_s:g} s")
        try:
            found, missing = self._ping_all(self._port)
        except PORT_ERRORS as e:
            self._drop_port()
            return BusLost(f"bus {self.cfg.port} lost ({e}); reopening every {self.reopen_every_s:g} s")
        if not found:
            return WrongBaud(f"no servo answered at {self.cfg.baud} baud on {self.cfg.port}; "
                             "wrong baud, or servo power off?")
        if missing:
            return ServoSilent(self.cfg.port, missing, self.cfg.baud)
        return None
