"""Lease request and reply messages (PROTOCOL.md), msgpack on `homie/<robot>/lease`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import msgpack

from homie_common.wire import unpack_map

# PROTOCOL.md's four, plus two homie additions a v1 robot answers with ok=False:
# `engage` (the holder leaves damping) and `damp` (the holder asks for damping).
OPS = ("acquire", "release", "transfer", "status", "engage", "damp")


@dataclass
class LeaseRequest:
    op: str
    source_id: int
    name: str = ""
    to: int | None = None
    auto: bool = False  # the requester is an autonomous policy: an operator may take over

    def to_bytes(self) -> bytes:
        msg: dict[str, Any] = {"op": self.op, "source_id": self.source_id, "name": self.name}
        if self.to is not None:
            msg["to"] = self.to
        if self.auto:
            msg["auto"] = True
        return msgpack.packb(msg)

    @classmethod
    def from_bytes(cls, data: bytes) -> LeaseRequest:
        """Parse a request; raises ValueError with the reason on anything malformed."""
        m = unpack_map(data, "lease request")
        op, sid = m.get("op"), m.get("source_id")
        if op not in OPS:
            raise ValueError(f"unknown lease op {op!r} (one of {', '.join(OPS)})")
        if not isinstance(sid, int) or not 0 <= sid <= 0xFFFF:
            raise ValueError("source_id must be an integer in 0..65535")
        to = m.get("to")
        if to is not None and (not isinstance(to, int) or not 0 <= to <= 0xFFFF):
            raise ValueError("to must be an integer in 0..65535")
        return cls(op=op, source_id=sid, name=str(m.get("name", "")), to=to, auto=bool(m.get("auto", False)))


@dataclass
class LeaseReply:
    ok: bool
    holder: int | None
    epoch: int
    reason: str | None = None
    holder_name: str | None = None

    def to_bytes(self) -> bytes:
        msg: dict[str, Any] = {"ok": self.ok, "holder": self.holder, "epoch": self.epoch}
        if self.reason is not None:
            msg["reason"] = self.reason
        if self.holder_name is not None:
            msg["holder_name"] = self.holder_name
        return msgpack.packb(msg)

    @classmethod
    def from_bytes(cls, data: bytes) -> LeaseReply:
        """Parse a reply; raises ValueError with the reason on anything malformed."""
        m = unpack_map(data, "lease reply")
        if not isinstance(m.get("ok"), bool):
            raise ValueError("lease reply has no boolean 'ok'")
        try:
            epoch = int(m.get("epoch", 0))
        except (TypeError, ValueError):
            raise ValueError(f"lease reply epoch is not an integer: {m.get('epoch')!r}") from None
        return cls(
            ok=m["ok"],
            holder=m.get("holder"),
            epoch=epoch,
            reason=m.get("reason"),
            holder_name=m.get("holder_name"),
        )
