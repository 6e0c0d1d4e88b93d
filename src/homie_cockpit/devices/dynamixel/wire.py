"""When reply bytes reach the host: the wire-time model that makes emulated read rates mean something.

A pty moves bytes instantly, so without a model any client reads thousands of times a
second. The model charges what a real U2D2 bus charges (docs/devices.md §1.7, §2.4):

- 10 bits per byte (8N1) at the bus baud, for the instruction and for every reply;
- each servo's Return Delay Time (2 µs units) before its reply starts;
- the FTDI latency timer: received bytes sit in the adapter until 62 of them fill a USB
  packet or the timer ticks (every `latency_timer_ms`), whichever comes first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

USB_PAYLOAD = 62  # bytes of serial data in one 64-byte FTDI USB packet


@dataclass(frozen=True)
class WireConfig:
    """Timing of the emulated bus; `latency_timer_ms` 0 delivers each reply as it ends."""

    latency_timer_ms: float = 1.0
    usb_payload: int = USB_PAYLOAD


@dataclass(frozen=True)
class Segment:
    """Bytes one servo puts on the bus, after it waits `delay_s` (its Return Delay Time)."""

    data: bytes
    delay_s: float


def byte_time(baud: int) -> float:
    return 10.0 / baud


def schedule(
    wire: WireConfig, baud: int, t_instruction: float, instruction_len: int, segments: list[Segment], epoch: float = 0.0
) -> list[tuple[float, bytes]]:
    """(time, bytes) deliveries to the host for one transaction, in time order.

    `t_instruction` is when the host wrote the instruction; servos start after its last
    byte is on the wire, each after the previous reply plus its own delay. Ticks of the
    latency timer fall on `epoch + k·latency_timer_ms`.
    """
    tb = byte_time(baud)
    t = t_instruction + instruction_len * tb
    times: list[float] = []
    data = bytearray()
    for seg in segments:
        t += seg.delay_s
        for _ in seg.data:
            t += tb
            times.append(t)
        data += seg.data
    if not data:
        return []
    period = wire.latency_timer_ms / 1000.0
    if period <= 0:
        return [(times[-1], bytes(data))]
    out: list[tuple[float, bytes]] = []
    n = len(data)
    i = 0
    tick = epoch + math.ceil((times[0] - epoch) / period) * period
    while i < n:
        j = i
        while j < n and times[j] <= tick and j - i < wire.usb_payload:
            j += 1
        if j - i == wire.usb_payload:  # a full USB packet goes at once
            out.append((times[j - 1], bytes(data[i:j])))
            i = j
            continue
        if j > i:
            out.append((tick, bytes(data[i:j])))
            i = j
        if i < n and times[i] > tick:
            tick = epoch + math.ceil((times[i] - epoch) / period) * period
    return out
