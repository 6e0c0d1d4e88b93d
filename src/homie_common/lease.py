"""Lease request and reply messages (docs/protocol.md), msgpack on `homie/<robot>/lease`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import msgpack

from homie_common.wire import unpack_map

# docs/protocol.md's four v1 ops, plus two homie additions a v1 robot answers with ok=False:
# `engage` (the holder leaves damping) and `damp` (the holder asks for damping).
# "reset": a simulated task scene starts a new episode (the holder only; `seed` picks the layout);
# "standup": a simulated robot that fell (or lies limp after an e-stop) is stood up (the holder only).
OPS = ("acquire", "release", "transfer", "status", "engage", "damp", "reset", "standup")
MAX_SEED = 2**31 - 1
# A name is shown to operators and echoed in every state message: 64 characters is a
# person's or a program's name, and keeps a 4 MiB "name" from growing each state 1000-fold.
MAX_NAME = 64
MAX_REQUEST_BYTES = 1024
# `acquire` answers the new holder with a random secret; every later change of that lease
# (release, transfer, engage, a repeated acquire) must carry it, so naming a holder's id,
# which every state message shows, is not enough to move its lease.
SECRET_BYTES = 16
# The reason an acquire is refused when the robot sees no liveliness token of the source: the
# cockpit declares its token again on hearing it (a link dropped on the robot's side only).
NO_TOKEN = "no liveliness token for this source yet"


@dataclass
class LeaseRequest:
    op: str
    source_id: int
    name: str = ""
    to: int | None = None
    auto: bool = False  # the requester is an autonomous policy: an operator may take over
    secret: bytes | None = None  # what `acquire` answered; needed by release, transfer, engage, reset
    seed: int | None = None  # reset: the episode's layout (None: the next seed)

    def to_bytes(self) -> bytes:
        msg: dict[str, Any] = {"op": self.op, "source_id": self.source_id, "name": self.name}
        if self.to is not None:
            msg["to"] = self.to
        if self.auto:
            msg["auto"] = True
        if self.secret is not None:
            msg["secret"] = self.secret
        if self.seed is not None:
            msg["seed"] = self.seed
        return msgpack.packb(msg, use_bin_type=True)

    @classmethod
    def from_bytes(cls, data: bytes) -> LeaseRequest:
        """Parse a request; raises ValueError with the reason on anything malformed."""
        if len(data) > MAX_REQUEST_BYTES:
            raise ValueError(f"lease request of {len(data)} bytes (at most {MAX_REQUEST_BYTES})")
        m = unpack_map(data, "lease request")
        op, sid = m.get("op"), m.get("source_id")
        if op not in OPS:
            raise ValueError(f"unknown lease op {op!r} (one of {', '.join(OPS)})")
        if not isinstance(sid, int) or not 0 <= sid <= 0xFFFF:
            raise ValueError("source_id must be an integer in 0..65535")
        to = m.get("to")
        if to is not None and (not isinstance(to, int) or not 0 <= to <= 0xFFFF):
            raise ValueError("to must be an integer in 0..65535")
        name = m.get("name", "")
        if not isinstance(name, str) or len(name) > MAX_NAME:
            raise ValueError(f"name must be a string of at most {MAX_NAME} characters")
        auto = m.get("auto", False)
        if not isinstance(auto, bool):
            raise ValueError("auto must be true or false")
        secret = m.get("secret")
        if secret is not None and (not isinstance(secret, bytes) or len(secret) != SECRET_BYTES):
            raise ValueError(f"secret must be {SECRET_BYTES} bytes")
        seed = m.get("seed")
        if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed <= MAX_SEED):
            raise ValueError(f"seed must be an integer in 0..{MAX_SEED}")
        return cls(op=op, source_id=sid, name=name, to=to, auto=auto, secret=secret, seed=seed)


@dataclass
class LeaseReply:
    ok: bool
    holder: int | None
    epoch: int
    reason: str | None = None
    holder_name: str | None = None
    secret: bytes | None = None  # only in the reply to the acquire that granted the lease

    def to_bytes(self) -> bytes:
        msg: dict[str, Any] = {"ok": self.ok, "holder": self.holder, "epoch": self.epoch}
        if self.reason is not None:
            msg["reason"] = self.reason
        if self.holder_name is not None:
            msg["holder_name"] = self.holder_name
        if self.secret is not None:
            msg["secret"] = self.secret
        return msgpack.packb(msg, use_bin_type=True)

    @classmethod
    def from_bytes(cls, data: bytes) -> LeaseReply:
        """Parse a reply; raises ValueError with the reason on anything malformed."""
        m = unpack_map(data, "lease reply")
        if not isinstance(m.get("ok"), bool):
            raise ValueError("lease reply has no boolean 'ok'")
        epoch, holder = m.get("epoch", 0), m.get("holder")
        if not isinstance(epoch, int) or isinstance(epoch, bool) or not 0 <= epoch <= 0xFFFF:
            raise ValueError(f"lease reply epoch is not a u16: {epoch!r}")
        if holder is not None and (not isinstance(holder, int) or isinstance(holder, bool) or not 0 <= holder <= 0xFFFF):
            raise ValueError(f"lease reply holder is not a source id: {holder!r}")
        reason, holder_name = m.get("reason"), m.get("holder_name")
        for what, v in (("reason", reason), ("holder_name", holder_name)):
            if v is not None and not isinstance(v, str):
                raise ValueError(f"lease reply {what} is not a string")
        secret = m.get("secret")
        if secret is not None and (not isinstance(secret, bytes) or len(secret) != SECRET_BYTES):
            raise ValueError(f"lease reply secret is not {SECRET_BYTES} bytes")
        return cls(ok=m["ok"], holder=holder, epoch=epoch, reason=reason, holder_name=holder_name, secret=secret)
