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
    # Each packet is put this many times: on a lossy best-effort link two copies turn 5 %
    # loss into about 0.25 %, where TCP would retransmit and stall every later command.
    copies: int = 1

    def __post_init__(self) -> None:
        if not 0 < self.rate_hz <= 2000:
            raise ValueError(f"--rate must be in (0, 2000] Hz, got {self.rate_hz}")
        if not 1 <= self.copies <= 4:
            raise ValueError(f"--copies must be 1 to 4, got {self.copies}")
        if not 0 <= self.source_id <= 0xFFFF:
            raise ValueError(f"--source-id must be in 0..65535, got {self.source_id}")
