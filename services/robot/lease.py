"""The lease arbiter: one holder per robot, decided here and nowhere else.

Pure logic with no Zenoh in it, so every rule is testable directly; the service feeds
it requests from the lease queryable and liveliness events from the token subscriber.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

from homie_common.keys import source_instance
from homie_common.lease import LeaseReply, LeaseRequest

EPOCH_MOD = 1 << 16  # the packet carries the epoch as u16


@dataclass
class LeaseArbiter:
    holder: int | None = None
    holder_name: str = ""
    epoch: int = 0
    alive: set[str] = field(default_factory=set)  # liveliness instances seen alive
    changes: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def _set_holder(self, holder: int | None, name: str = "") -> None:
        self.holder = holder
        self.holder_name = name if holder is not None else ""
        self.epoch = (self.epoch + 1) % EPOCH_MOD
        self.changes += 1

    def _reply(self, ok: bool, reason: str | None = None) -> LeaseReply:
        return LeaseReply(ok, self.holder, self.epoch, reason, self.holder_name or None)

    def handle(self, req: LeaseRequest) -> LeaseReply:
        with self._lock:
            if req.op == "status":
                return self._reply(True)
            if req.op == "acquire":
                if self.holder == req.source_id:
                    return self._reply(True)
                if self.holder is not None:
                    return self._reply(False, f"held by {self.holder_name or 'source'} ({self.holder})")
                if source_instance(req.source_id) not in self.alive:
                    return self._reply(False, "no liveliness token for this source yet")
                self._set_holder(req.source_id, req.name)
                return self._reply(True)
            if self.holder != req.source_id:
                return self._reply(False, "not the holder")
            if req.op == "release":
                self._set_holder(None)
                return self._reply(True)
            if req.op == "transfer":
                if req.to is None:
                    return self._reply(False, "transfer needs 'to'")
                if source_instance(req.to) not in self.alive:
                    return self._reply(False, f"source {req.to} has no liveliness token")
                self._set_holder(req.to, f"from {self.holder_name}")
                return self._reply(True)
            return self._reply(False, f"unknown op {req.op}")

    def token_appeared(self, instance: str) -> None:
        with self._lock:
            self.alive.add(instance)

    def token_gone(self, instance: str) -> bool:
        """Forget a token; True if that was the holder, whose lease then lapses."""
        with self._lock:
            self.alive.discard(instance)
            if self.holder is not None and source_instance(self.holder) == instance:
                self._set_holder(None)
                return True
            return False

    def allows(self, source_id: int, epoch: int) -> bool:
        with self._lock:
            return self.holder is not None and source_id == self.holder and epoch == self.epoch
