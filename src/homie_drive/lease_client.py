"""Asking the robot for its lease over `homie/<robot>/lease`."""

from __future__ import annotations

import time
from collections.abc import Callable

import zenoh

from homie_common.keys import RobotKeys
from homie_common.lease import LeaseReply, LeaseRequest


WAIT_NOTE_S = 5.0  # how often a waiting acquire says what it waits for


class LeaseError(RuntimeError):
    """The lease was not granted; `reply` is the robot's last answer (None: it never answered)."""

    def __init__(self, message: str, reply: LeaseReply | None = None) -> None:
        super().__init__(message)
        self.reply = reply


def lease_request(session: zenoh.Session, keys: RobotKeys, req: LeaseRequest, timeout: float = 1.0) -> LeaseReply | None:
    """One request; None when no robot answered. A malformed reply (not the robot's arbiter)
    is skipped, as if that replier were silent."""
    for reply in session.get(keys.lease, payload=req.to_bytes(), timeout=timeout):
        if reply.ok is not None:
            try:
                return LeaseReply.from_bytes(reply.ok.payload.to_bytes())
            except ValueError:
                continue
    return None


def acquire(
    session: zenoh.Session,
    keys: RobotKeys,
    source_id: int,
    name: str,
    wait_s: float,
    stop,
    *,
    auto: bool = False,
    queue: bool = False,
    secret: bytes | None = None,
    on_wait: Callable[[str], None] | None = None,
) -> LeaseReply:
    """Acquire, retrying while the robot is not up yet or has not seen our token.

    `wait_s` 0 waits until `stop` is set; `on_wait` hears, every few seconds, what we are
    waiting for. With `queue`, also wait (without limit) while someone else holds the
    lease: a handover (`transfer` to us) or a release lets us in. Raises LeaseError when
    the robot refuses for good or when no robot answered within `wait_s`. The granting
    reply carries the lease secret that every later change of the lease must show
    (`secret`, for an acquire of a lease this process already holds).
    """
    t0 = time.monotonic()
    deadline = t0 + wait_s if wait_s > 0 else float("inf")
    next_note = t0 + WAIT_NOTE_S
    last: LeaseReply | None = None
    while not stop.is_set():
        last = lease_request(session, keys, LeaseRequest("acquire", source_id, name, auto=auto, secret=secret))
        if last is not None and last.ok:
            return last
        if last is not None and last.holder is not None:
            if queue:
                deadline = time.monotonic() + wait_s if wait_s > 0 else deadline
            else:
                raise LeaseError(f"robot {keys.robot} refused the lease: {last.reason}", last)
        now = time.monotonic()
        if now > deadline:
            break
        if on_wait is not None and now >= next_note:
            next_note = now + WAIT_NOTE_S
            waited = f"{now - t0:.0f} s"
            on_wait(f"waiting {waited} for robot {keys.robot!r} on {keys.lease}: no answer yet (is homie-robot running? "
                    "a simulated robot can take a minute to start on a busy machine); Ctrl-C to stop" if last is None else
                    f"waiting {waited} for robot {keys.robot!r}: {last.reason}; Ctrl-C to stop")
        stop.wait(0.1)
    if stop.is_set():
        raise LeaseError(f"stopped while waiting for robot {keys.robot!r}" + (" (it never answered)" if last is None else ""),
                         last)
    if last is None:
        raise LeaseError(f"no robot {keys.robot!r} answered on {keys.lease} within {wait_s:g} s (is homie-robot running?)")
    raise LeaseError(f"robot {keys.robot} refused the lease: {last.reason}", last)
