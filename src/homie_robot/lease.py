"""The lease arbiter: one holder per robot, decided here and nowhere else.

Pure logic with no Zenoh in it, so every rule is testable directly; the service feeds
it requests from the lease queryable, liveliness events from the token subscriber and
the holder's command silence from the control loop.

Rules: acquire succeeds when the lease is free (or already yours) and your liveliness
token is alive; an operator (not `auto`) may always take over from an autonomous holder;
release and transfer only by the holder, transfer only to a live source. The lease lapses
when the holder's token goes or it sends nothing valid for the silence limit. Every
change of holder bumps the u16 epoch and is reported to `on_change`.

Who is the holder is decided by a secret, not by a source id that any state message
shows: the acquire that grants the lease answers with a fresh random secret, and a
release, transfer, engage or repeated acquire must carry it. A transferred lease has no
secret until its new holder acquires it. Liveliness is tracked by the full token key, so
declaring and dropping some other key that ends in the holder's id lapses nothing.
"""

from __future__ import annotations

import hmac
import secrets
import threading
from dataclasses import dataclass, field
from typing import Callable

from homie_common.keys import instance_of, source_instance
from homie_common.lease import NO_TOKEN, SECRET_BYTES, LeaseReply, LeaseRequest

EPOCH_MOD = 1 << 16  # the packet carries the epoch as u16


@dataclass
class LeaseCounters:
    refused: int = 0
    lapsed: int = 0
    takeovers: int = 0
    transfers: int = 0
    malformed: int = 0  # requests that were not a lease request at all (answered "bad request")


@dataclass
class LeaseArbiter:
    on_change: Callable[["LeaseArbiter", str], None] | None = None
    holder: int | None = None
    holder_name: str = ""
    holder_auto: bool = False
    epoch: int = 0
    granted_ns: int = 0  # monotonic time of the last change of holder
    alive: set[str] = field(default_factory=set)  # liveliness instances with at least one live token
    _keys: dict[str, set[str]] = field(default_factory=dict, repr=False)  # instance -> its live token keys
    _secret: bytes | None = field(default=None, repr=False)  # the holder's; None: not claimed yet
    counters: LeaseCounters = field(default_factory=LeaseCounters)
    _lock: threading.RLock = field(default_factory=threading.RLock, repr=False)

    def _set_holder(self, holder: int | None, name: str, auto: bool, why: str, now_ns: int) -> None:
        self.holder = holder
        self._secret = None
        self.holder_name = name if holder is not None else ""
        self.holder_auto = auto and holder is not None
        self.epoch = (self.epoch + 1) % EPOCH_MOD
        self.granted_ns = now_ns
        if self.on_change is not None:
            self.on_change(self, why)

    def _reply(self, ok: bool, reason: str | None = None) -> LeaseReply:
        if not ok:
            self.counters.refused += 1
        return LeaseReply(ok, self.holder, self.epoch, reason, self.holder_name or None)

    def _granted(self) -> LeaseReply:
        """The reply to a granting acquire: it alone carries the new holder's secret."""
        if self._secret is None:
            self._secret = secrets.token_bytes(SECRET_BYTES)
        reply = self._reply(True)
        reply.secret = self._secret
        return reply

    def proves_holder(self, req: LeaseRequest) -> bool:
        """The request comes from the holder: its id and the secret its acquire was given."""
        with self._lock:
            return (self.holder is not None and req.source_id == self.holder and self._secret is not None
                    and req.secret is not None and hmac.compare_digest(req.secret, self._secret))

    def handle(self, req: LeaseRequest, now_ns: int = 0) -> LeaseReply:
        with self._lock:
            if req.op == "status":
                return LeaseReply(True, self.holder, self.epoch, None, self.holder_name or None)
            if req.op == "acquire":
                return self._acquire(req, now_ns)
            if self.holder != req.source_id:
                return self._reply(False, "not the holder")
            if not self.proves_holder(req):
                return self._reply(False, "not the holder's lease secret (the one its acquire was answered with)")
            if req.op == "release":
                self._set_holder(None, "", False, f"released by {req.source_id}", now_ns)
                return self._reply(True)
            if req.op == "transfer":
                if req.to is None:
                    return self._reply(False, "transfer needs 'to'")
                if source_instance(req.to) not in self.alive:
                    return self._reply(False, f"source {req.to} has no liveliness token")
                self.counters.transfers += 1
                self._set_holder(req.to, f"from {self.holder_name or req.source_id}", False, f"transferred to {req.to}", now_ns)
                return self._reply(True)
            return self._reply(False, f"op {req.op} is not a lease change")

    def _acquire(self, req: LeaseRequest, now_ns: int) -> LeaseReply:
        if self.holder == req.source_id:
            if self._secret is None:  # handed over by a transfer: the first acquire claims it
                return self._granted()
            if self.proves_holder(req):
                return self._granted()
            return self._reply(False, f"held by source {self.holder} in another session (no matching lease secret)")
        if source_instance(req.source_id) not in self.alive:
            return self._reply(False, NO_TOKEN)
        if self.holder is None:
            self._set_holder(req.source_id, req.name, req.auto, f"acquired by {req.source_id}", now_ns)
            return self._granted()
        if self.holder_auto and not req.auto:
            self.counters.takeovers += 1
            why = f"operator {req.source_id} took over from autonomous {self.holder}"
            self._set_holder(req.source_id, req.name, False, why, now_ns)
            return self._granted()
        return self._reply(False, f"held by {self.holder_name or 'source'} ({self.holder})")

    def mark_auto(self, source_id: int) -> None:
        """The holder's packets say SOURCE_AUTO: treat it as autonomous from now on."""
        with self._lock:
            if self.holder == source_id:
                self.holder_auto = True

    def token_appeared(self, key: str) -> None:
        """A liveliness token appeared: its full key (`homie/<robot>/alive/<role>/<instance>`) or an instance."""
        with self._lock:
            instance = instance_of(key)
            self._keys.setdefault(instance, set()).add(key)
            self.alive.add(instance)

    def token_gone(self, key: str, now_ns: int = 0) -> bool:
        """Forget a token; True if it was the holder's last one, whose lease then lapses."""
        with self._lock:
            instance = instance_of(key)
            keys = self._keys.get(instance, set())
            keys.discard(key)
            if keys:
                return False  # another token of this instance is still alive: nothing lapses
            self._keys.pop(instance, None)
            self.alive.discard(instance)
            if self.holder is not None and source_instance(self.holder) == instance:
                self.counters.lapsed += 1
                self._set_holder(None, "", False, f"holder {instance} lost its liveliness token", now_ns)
                return True
            return False

    def check_silence(self, now_ns: int, last_valid_ns: int | None, silence_ns: int) -> bool:
        """Lapse the lease if the holder sent nothing valid for `silence_ns`; True if it did."""
        with self._lock:
            if self.holder is None:
                return False
            since = max(self.granted_ns, last_valid_ns or 0)
            if now_ns - since <= silence_ns:
                return False
            self.counters.lapsed += 1
            self._set_holder(None, "", False, f"holder {self.holder} sent nothing valid for {silence_ns / 1e9:g} s", now_ns)
            return True

    def packet_key(self) -> bytes | None:
        """The secret the holder's command packets are tagged with; None until it acquires."""
        with self._lock:
            return self._secret

    def allows(self, source_id: int, epoch: int) -> bool:
        with self._lock:
            return self.holder is not None and source_id == self.holder and epoch == self.epoch

    def is_holder(self, source_id: int) -> bool:
        with self._lock:
            return self.holder == source_id
