"""`ExoArms`: the operator's 14 arm joint angles, in the G1 arm order of homie's packets.

One `BusReader` thread per U2D2 keeps the latest raw positions; `read()` joins them into
one `ExoReading` without touching a bus, so the 250 Hz command sender never waits on
serial I/O. A reading is `valid` only when every bus answered within `stale_after_s` and
none reports an error; otherwise its angles are the last known and the sender should
treat the arms as absent.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from homie_cockpit.devices.dynamixel.angles import JOINT_NAMES, N_JOINTS, AngleMap
from homie_cockpit.devices.dynamixel.bus import BusConfig, BusReader, Method
from homie_cockpit.devices.dynamixel.errors import ExoError
from homie_cockpit.devices.dynamixel.port import usb_serial


@dataclass(frozen=True)
class ExoConfig:
    buses: tuple[BusConfig, ...]
    method: Method = "auto"  # auto: Fast Sync Read where the SDK and every servo's firmware allow it
    stale_after_s: float = 0.1
    reopen_every_s: float = 0.5
    start_timeout_s: float = 5.0
    scan_bauds: bool = True  # on silence, try the other XL330 bauds to say which one the servos use
    serial: str | None = None  # the device key for calibration; None: the adapters' USB serials

    @classmethod
    def one_bus(cls, port: str, baud: int = 1_000_000, ids: Sequence[int] = range(1, 15),
                latency_timer_ms: float | None = None, **kw) -> ExoConfig:
        """All 14 servos on one U2D2: IDs in G1 arm order (left 1-7, right 8-14 by default)."""
        bus = BusConfig(port, tuple(ids), tuple(range(len(ids))), baud, latency_timer_ms)
        return cls(buses=(bus,), **kw)

    @classmethod
    def two_buses(cls, left_port: str, right_port: str, baud: int = 1_000_000,
                  left_ids: Sequence[int] = range(1, 8), right_ids: Sequence[int] = range(1, 8),
                  latency_timer_ms: float | None = None, **kw) -> ExoConfig:
        """One U2D2 per arm, each arm's servos in G1 order (IDs 1-7 on both by default)."""
        left = BusConfig(left_port, tuple(left_ids), tuple(range(7)), baud, latency_timer_ms)
        right = BusConfig(right_port, tuple(right_ids), tuple(range(7, 14)), baud, latency_timer_ms)
        return cls(buses=(left, right), **kw)

    def __post_init__(self) -> None:
        joints = sorted(j for b in self.buses for j in b.joints)
        if joints != list(range(N_JOINTS)):
            raise ValueError(f"the buses must drive each of the {N_JOINTS} arm joints exactly once, got {joints}")


@dataclass(frozen=True)
class ExoReading:
    q: np.ndarray  # 14 rad, G1 arm order (left shoulder pitch ... right wrist yaw)
    counts: np.ndarray  # the raw signed Present Positions behind q, same order
    valid: bool
    t: float  # time.monotonic() when the oldest bus read in it completed
    t_request: float  # when the earliest of those reads was requested (nothing in it is older)
    rates_hz: tuple[float, ...]  # full reads per second, per bus
    errors: tuple[str | None, ...] = field(default=())  # per bus; None when healthy


class ExoArms:
    """The exoskeleton as an input: `start()`, then `read()` as often as wanted, then `close()`."""

    joint_names = JOINT_NAMES

    def __init__(self, config: ExoConfig, angles: AngleMap | None = None) -> None:
        self.config = config
        self.angles = angles or AngleMap.identity()
        self.readers: list[BusReader] = []

    def start(self) -> ExoArms:
        """Open every bus and wait for its first read; raise the first bus's error if any fails.

        With an `AngleMap` that has a start pose, also check the operator holds it and raise
        `CalibrationMismatch`, naming the joints, when one is a quarter turn or more away.
        """
        c = self.config
        self.readers = [BusReader(b, c.method, c.reopen_every_s, scan_bauds=c.scan_bauds) for b in c.buses]
        for r in self.readers:
            r.start()
        try:
            deadline = time.monotonic() + c.start_timeout_s
            for r in self.readers:
                r.first_result.wait(max(0.0, deadline - time.monotonic()))
                sample, err = r.latest()
                if err is not None and sample is None:
                    raise err
                if sample is None:
                    raise ExoError(f"bus {r.name}: no reading within {c.start_timeout_s:g} s")
            reading = self.wait_valid(max(0.1, deadline - time.monotonic()))
            self.angles.check(reading.counts)
        except BaseException:
            self.close()
            raise
        return self

    def wait_valid(self, timeout_s: float = 1.0) -> ExoReading:
        """The next valid reading; raises the buses' errors if none comes within `timeout_s`."""
        deadline = time.monotonic() + timeout_s
        while True:
            r = self.read()
            if r is not None and r.valid:
                return r
            if time.monotonic() > deadline:
                why = "; ".join(e for e in (r.errors if r else ()) if e) or "no fresh reading"
                raise ExoError(f"exoskeleton not readable: {why}")
            time.sleep(0.002)

    def read(self) -> ExoReading | None:
        """The latest angles; None until every bus has been read once."""
        counts = np.zeros(N_JOINTS, dtype=np.int64)
        oldest = requested = float("inf")
        errors: list[str | None] = []
        for r in self.readers:
            sample, err = r.latest()
            if sample is None:
                return None
            counts[list(r.cfg.joints)] = sample.counts
            oldest = min(oldest, sample.t)
            requested = min(requested, sample.t_request)
            errors.append(str(err) if err is not None else None)
        if not self.readers:
            return None
        fresh = time.monotonic() - oldest <= self.config.stale_after_s
        return ExoReading(
            q=self.angles.angles(counts), counts=counts, valid=fresh and not any(errors), t=oldest, t_request=requested,
            rates_hz=tuple(r.rate_hz() for r in self.readers), errors=tuple(errors),
        )

    def device_serial(self) -> str:
        """The key of this exoskeleton's calibration: its adapters' USB serials, joined by '+'."""
        if self.config.serial:
            return self.config.serial
        serials = []
        for b in self.config.buses:
            s = b.serial or usb_serial(b.port)
            if not s:
                raise ExoError(f"bus {b.port} has no USB serial number (a pty?): configure the device serial")
            serials.append(s)
        return "+".join(serials)

    def close(self) -> None:
        for r in self.readers:
            r.stop()

    def __enter__(self) -> ExoArms:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()
