"""One-time servo setup: Return Delay Time 0 and a fast baud on every servo of a bus.

Factory XL330s answer at 57600 baud after a 500 µs Return Delay Time; with 14 of them
that alone caps reads near 100 Hz (docs/devices.md §1.7). Both registers are EEPROM, so torque
must be off while writing them (it always is on a passive exoskeleton, but we make sure).
The USB adapter's latency timer is the third limit and is not a servo register: `setup`
reports it and says how to set it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from dynamixel_sdk import COMM_SUCCESS, PacketHandler

from homie_cockpit.devices.dynamixel import control_table as ct
from homie_cockpit.devices.dynamixel import protocol as p
from homie_cockpit.devices.dynamixel.errors import ExoError, ServoSilent, WrongBaud
from homie_cockpit.devices.dynamixel.port import (
    FTDI_DEFAULT_LATENCY_MS,
    WaitingPort,
    close_port,
    latency_timer_file,
    open_port,
    read_latency_timer,
)


@dataclass(frozen=True)
class SetupConfig:
    port: str
    ids: tuple[int, ...] = tuple(range(1, 15))
    baud_now: int = 57_600  # the factory default
    baud_new: int = 1_000_000
    return_delay_us: int = 0
    latency_timer_ms: float | None = None  # for the SDK's timeouts; None: the adapter's, or 16


@dataclass
class SetupReport:
    written: dict[int, list[str]] = field(default_factory=dict)  # per ID, what changed
    latency_note: str = ""


def latency_note(path: str) -> str:
    """What the operator should know (and do) about the adapter's latency timer."""
    lt = read_latency_timer(path)
    f = latency_timer_file(path)
    if lt is None:
        return (f"{path} has no FTDI latency timer to set (no {f.parent.parent}/{f.parent.name}: "
                "a pty, or a CDC-ACM adapter that has none).")
    if lt <= 1:
        return f"USB latency timer of {path} is {lt} ms: good."
    return (
        f"USB latency timer of {path} is {lt} ms: every read waits for it, capping the exoskeleton near "
        f"{1000 // (lt + 1)} Hz. Set it to 1 ms now with `echo 1 | sudo tee {f}`; it resets when the adapter is "
        'replugged, so also add a udev rule: ACTION=="add", SUBSYSTEM=="usb-serial", DRIVER=="ftdi_sio", '
        'ATTR{latency_timer}="1"'
    )


def _check(what: str, dxl_id: int, port: str, res: int, err: int) -> None:
    if res != COMM_SUCCESS:
        raise ExoError(f"servo ID {dxl_id} on bus {port}: {what} got no valid reply (result {res})")
    if err & 0x7F:
        raise ExoError(f"servo ID {dxl_id} on bus {port}: {what} refused ({p.ERROR_NAMES.get(err & 0x7F, err)})")


def _ping_all(ph: PacketHandler, port: WaitingPort, ids: Sequence[int]) -> list[int]:
    return [i for i in ids if ph.ping(port, i)[1] != COMM_SUCCESS]


def setup(cfg: SetupConfig, say: Callable[[str], None] = print) -> SetupReport:
    """Write RDT and baud (addr 9 and 8) on every servo, then check they answer at the new baud."""
    if cfg.baud_new not in ct.BAUD_TO_CODE:
        raise ValueError(f"{cfg.baud_new} is not an XL330 baud ({', '.join(map(str, sorted(ct.BAUD_TO_CODE)))})")
    if not 0 <= cfg.return_delay_us <= 508 or cfg.return_delay_us % 2:
        raise ValueError("return delay must be an even number of µs in 0..508")
    lt = cfg.latency_timer_ms or read_latency_timer(cfg.port) or FTDI_DEFAULT_LATENCY_MS
    ph = PacketHandler(2.0)
    report = SetupReport()
    port = open_port(cfg.port, cfg.baud_now, lt)
    try:
        missing = _ping_all(ph, port, cfg.ids)
        if len(missing) == len(cfg.ids):
            raise WrongBaud(f"no servo answered at {cfg.baud_now} baud on {cfg.port}; wrong baud?")
        if missing:
            raise ServoSilent(cfg.port, missing, cfg.baud_now)
        rdt = cfg.return_delay_us // 2
        code = ct.BAUD_TO_CODE[cfg.baud_new]
        for i in cfg.ids:
            changed = report.written.setdefault(i, [])
            torque, res, err = ph.read1ByteTxRx(port, i, ct.ADDR_TORQUE_ENABLE)
            _check("reading Torque Enable", i, cfg.port, res, err)
            if torque:
                _check("torque off", i, cfg.port, *ph.write1ByteTxRx(port, i, ct.ADDR_TORQUE_ENABLE, 0))
                changed.append("torque off")
            _check("writing Return Delay Time", i, cfg.port, *ph.write1ByteTxRx(port, i, ct.ADDR_RETURN_DELAY_TIME, rdt))
            changed.append(f"return delay {cfg.return_delay_us} µs")
            if cfg.baud_new != cfg.baud_now:
                # The status comes back at the old baud; the servo listens at the new one after it.
                _check("writing Baud Rate", i, cfg.port, *ph.write1ByteTxRx(port, i, ct.ADDR_BAUD_RATE, code))
                changed.append(f"baud {cfg.baud_new}")
            say(f"servo {i}: {', '.join(changed)}")
    finally:
        close_port(port)
    time.sleep(0.05)
    port = open_port(cfg.port, cfg.baud_new, lt)
    try:
        missing = _ping_all(ph, port, cfg.ids)
        if missing:
            raise ServoSilent(cfg.port, missing, cfg.baud_new)
        for i in cfg.ids:
            v, res, err = ph.read1ByteTxRx(port, i, ct.ADDR_RETURN_DELAY_TIME)
            _check("reading back Return Delay Time", i, cfg.port, res, err)
            if v != rdt:
                raise ExoError(f"servo ID {i} on bus {cfg.port}: Return Delay Time reads {v}, wrote {rdt}")
    finally:
        close_port(port)
    say(f"all {len(cfg.ids)} servos answer at {cfg.baud_new} baud with a {cfg.return_delay_us} µs return delay")
    report.latency_note = latency_note(cfg.port)
    say(report.latency_note)
    return report
