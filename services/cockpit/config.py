"""Typed configuration of the cockpit; the command line fills it."""

from __future__ import annotations

import random
from dataclasses import dataclass, field


def random_source_id() -> int:
    return random.SystemRandom().randint(1, 0xFFFF)


@dataclass
class CockpitConfig:
    robot: str = "g1a"
    profile: str = "g1"
    rate_hz: float = 250.0
    source_id: int = field(default_factory=random_source_id)
    name: str = "cockpit"
    lease_wait_s: float = 10.0
    rt_priority: int = 10  # SCHED_FIFO for the sender and Zenoh threads; 0 = off
    auto: bool = False  # send as an autonomous source (SOURCE_AUTO): an operator may take over
    queue_for_lease: bool = False  # wait while another source holds the lease

    def __post_init__(self) -> None:
        if not 0 < self.rate_hz <= 2000:
            raise ValueError(f"--rate must be in (0, 2000] Hz, got {self.rate_hz}")
        if not 0 <= self.source_id <= 0xFFFF:
            raise ValueError(f"--source-id must be in 0..65535, got {self.source_id}")
