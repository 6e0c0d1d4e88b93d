"""Asking the robot for its lease over `homie/<robot>/lease`."""

from __future__ import annotations

import time

import zenoh

from homie_common.keys import RobotKeys
from homie_common.lease import LeaseReply, LeaseRequest


class LeaseError(RuntimeError):
    pass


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
) -> LeaseReply:
    """Acquire, retrying while the robot is not up yet or has not seen our token.

    With `queue`, also wait (without limit) while someone else holds the lease: a
    handover (`transfer` to us) or a release lets us in. Raises LeaseError when the robot
    refuses for good or when no robot answered within `wait_s`. The granting reply carries
    the lease secret that every later change of the lease must show (`secret`, for an
    acquire of a lease this process already holds).
    """
    deadline = time.monotonic() + wait_s
    last: LeaseReply | None = None
    while not stop.is_set():
        last = lease_request(session, keys, LeaseRequest("acquire", source_id, name, auto=auto, secret=secret))
        if last is not None and last.ok:
            return last
        if last is not None and last.holder is not None:
            if queue:
                deadline = time.monotonic() + wait_s
            else:
                raise LeaseError(f"robot {keys.robot} refused the lease: {last.reason}")
        if time.monotonic() > deadline:
            break
        stop.wait(0.1)
    if stop.is_set():
        raise LeaseError("stopped before the lease was acquired")
    if last is None:
        raise LeaseError(f"no robot {keys.robot!r} answered on {keys.lease} within {wait_s:g} s (is homie-robot running?)")
    raise LeaseError(f"robot {keys.robot} refused the lease: {last.reason}")
