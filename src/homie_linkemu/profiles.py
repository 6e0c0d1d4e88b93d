"""Link profiles: what one direction of the emulated Wi-Fi does to each packet.

A profile is a plain frozen value so it can be swapped at run time in one assignment
and shown on the command line; the presets name the links docs/networking.md §3.2 measured with.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

MTU = 1500


@dataclass(frozen=True)
class LinkProfile:
    """One-way impairments. Delay and jitter in ms, loss in percent, rate in Mbit/s.

    Each packet waits `delay_ms` plus a uniform draw in ±`jitter_ms` (never below 0) and
    leaves in arrival order, as on Wi-Fi, where frames are not reordered. `rate_mbit`
    (None: no cap) is a token bucket of `burst_kb` with a queue of `queue_ms` of traffic
    at that rate; a packet that finds the queue full is dropped, like a full Wi-Fi queue.
    """

    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    loss_pct: float = 0.0
    rate_mbit: float | None = None
    burst_kb: float = 16.0
    queue_ms: float = 50.0

    def __post_init__(self) -> None:
        for name in ("delay_ms", "jitter_ms", "loss_pct", "burst_kb", "queue_ms"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.loss_pct > 100:
            raise ValueError(f"loss_pct must be <= 100, got {self.loss_pct!r}")
        if self.rate_mbit is not None:
            r = self.rate_mbit
            if not (isinstance(r, (int, float)) and math.isfinite(r) and r > 0):
                raise ValueError(f"rate_mbit must be > 0 or None, got {r!r}")

    @property
    def rate_bytes_per_s(self) -> float | None:
        return None if self.rate_mbit is None else self.rate_mbit * 1e6 / 8

    @property
    def burst_bytes(self) -> int:
        """Bucket depth; at least one full-size packet so the cap can never stall."""
        return max(int(self.burst_kb * 1024), MTU)

    @property
    def queue_bytes(self) -> int:
        """Queue bound in bytes for the cap; at least two full-size packets."""
        rate = self.rate_bytes_per_s or 0.0
        return max(int(rate * self.queue_ms / 1000), 2 * MTU)

    def with_changes(self, **changes: Any) -> "LinkProfile":
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    def describe(self) -> str:
        parts = [f"{self.delay_ms:g} ± {self.jitter_ms:g} ms", f"{self.loss_pct:g} % loss"]
        parts.append("no cap" if self.rate_mbit is None else f"{self.rate_mbit:g} Mbit/s cap")
        return ", ".join(parts)


PRESETS: dict[str, LinkProfile] = {
    "clean": LinkProfile(),
    "wifi-good": LinkProfile(delay_ms=3.0, jitter_ms=2.0, loss_pct=1.0),
    "wifi-20mbit": LinkProfile(delay_ms=3.0, jitter_ms=2.0, loss_pct=1.0, rate_mbit=20.0),
    "wifi-bad": LinkProfile(delay_ms=10.0, jitter_ms=8.0, loss_pct=5.0, rate_mbit=8.0),
}


def get_profile(profile: str | LinkProfile) -> LinkProfile:
    """A preset by name, or the profile itself; unknown names list the known ones."""
    if isinstance(profile, LinkProfile):
        return profile
    try:
        return PRESETS[profile]
    except KeyError:
        raise ValueError(f"unknown link profile {profile!r}; known: {', '.join(PRESETS)}") from None


def profile_from_dict(data: dict[str, Any]) -> LinkProfile:
    """Rebuild a profile sent over the control socket, refusing unknown fields."""
    known = set(LinkProfile.__dataclass_fields__)
    extra = set(data) - known
    if extra:
        raise ValueError(f"unknown profile fields: {', '.join(sorted(extra))}")
    return LinkProfile(**data)
