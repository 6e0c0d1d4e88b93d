"""When the cockpit's Zenoh session has gone half-open to its robot, and should be replaced.

A gap one way and then both ways, near the 1 s link lease (Wi-Fi that fades before it
drops): the robot's side of the transport expires and its goodbye is lost, the cockpit's
side never expires, and when the link returns the cockpit's links rejoin its old
transport while the robot opens a new one. Zenoh then announces nothing again over the
transport the cockpit never lost: the robot no longer sees the cockpit's liveliness token
(every acquire is refused for want of it), its command subscriber or the cockpit's state
subscriber, and the robot holds for good although every link is up. Reproduced through
the link emulator (tests/e2e/test_wifi_halfopen.py); declaring the token or the token
subscriber anew on the same sessions did not reach the far side.

What mends it is a session the robot has never seen: new links, and every declaration
announced afresh. This module only decides when; the driver moves its token, state
subscriber and command publisher. The signs, each of which a plain long gap does not give:

- the robot answers a lease request but sees no liveliness token of ours;
- the lease lapses again within `relapse_s` of our taking it back (our commands do not
  arrive, though the robot hears our lease requests);
- no robot state for `deaf_s` while the robot answers a lease request.

A link that is simply down gives none of them (each needs the robot to answer, or to have
answered a moment before), and there is at most one move per `every_s`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from homie_common.lease import NO_TOKEN, LeaseReply


@dataclass
class HalfOpenWatch:
    relapse_s: float = 2.5
    deaf_s: float = 3.0
    every_s: float = 5.0
    probe_every_s: float = 1.0  # how often a silent robot is asked whether it still answers
    _probed_at: float = field(default=float("-inf"), repr=False)
    _retaken_at: float = field(default=float("-inf"), repr=False)
    _moved_at: float = field(default=float("-inf"), repr=False)

    def retaken(self, now: float) -> None:
        """We hold the lease again (after a lapse)."""
        self._retaken_at = now

    def after_refusal(self, reply: LeaseReply | None, now: float) -> str | None:
        """Why to move after an acquire was refused (None: not a half-open sign)."""
        if reply is not None and reply.reason == NO_TOKEN:
            return self._move(now, "the robot answers but sees no liveliness token of ours")
        return None

    def after_lapse(self, now: float) -> str | None:
        """Why to move when the lease lapsed from us (None: an ordinary lapse, after a gap)."""
        since = now - self._retaken_at
        if since < self.relapse_s:
            return self._move(now, f"the lease lapsed again {since:.1f} s after we took it back: our commands do not reach the robot")
        return None

    def deaf(self, last_state_at: float | None, now: float) -> bool:
        """No state for `deaf_s` (None: none yet; never deaf before the first): time to ask
        the robot whether it answers (at most every `probe_every_s`)."""
        if last_state_at is None or now - last_state_at <= self.deaf_s or now - self._moved_at < self.every_s:
            return False
        if now - self._probed_at < self.probe_every_s:
            return False
        self._probed_at = now
        return True

    def after_silence(self, answered: bool, silent_s: float, now: float) -> str | None:
        """Why to move when no state came for a while; `answered`: the robot answered a lease request meanwhile."""
        if answered:
            return self._move(now, f"no robot state for {silent_s:.1f} s though the robot answers lease requests")
        return None

    def _move(self, now: float, why: str) -> str | None:
        if now - self._moved_at < self.every_s:
            return None
        self._moved_at = now
        return why
