"""Typed configuration of whatever drives a robot: the one place its defaults live; command lines are built from it."""

from __future__ import annotations

import random
from dataclasses import dataclass, field

from homie_cli.options import opt


def random_source_id() -> int:
    return random.SystemRandom().randint(1, 0xFFFF)


@dataclass
class DriveConfig:
    robot: str = field(default="g1a", metadata=opt("robot id to drive", metavar="ID"))
    profile: str = field(default="g1", metadata=opt("robot profile name or TOML path"))
    rate_hz: float = field(default=250.0, metadata=opt("packets per second", flag="--rate", unit="Hz"))
    source_id: int = field(default_factory=random_source_id, metadata=opt("this source's id, 0..65535", metavar="ID"))
    name: str = field(default="cockpit", metadata=opt("name shown to other operators"))
    # A simulated robot on a loaded machine took 31-64 s to publish its first state: by default
    # a cockpit waits for as long as the operator does (a status line says what for; Ctrl-C ends it).
    lease_wait_s: float = field(default=0.0, metadata=opt(
        "how long to wait for the robot, 0 = until Ctrl-C", flag="--lease-wait", unit="s"))
    rt_priority: int = field(default=10, metadata=opt("SCHED_FIFO priority of the sender and Zenoh threads, 0 = off"))
    auto: bool = field(default=False, metadata=opt(
        "send as an autonomous source (SOURCE_AUTO), as a policy does; an operator may take over"))
    queue_for_lease: bool = field(default=False, metadata=opt(
        "wait in line while another source holds the lease", flag="--wait-for-lease"))
    # Each packet is put this many times: on a lossy best-effort link two copies turn 5 %
    # loss into about 0.25 %, where TCP would retransmit and stall every later command.
    copies: int = field(default=1, metadata=opt(
        "put each packet N times; 2 on a lossy UDP link: the robot keeps the first copy and counts the rest as repeats"))
    # Two scripted cockpits started one after the other begin their scripts when each is up,
    # seconds apart on a busy machine; a handover needs them in step. None: when the loop starts.
    start_at: float | None = field(default=None, metadata=opt(
        "the input's time zero: a Unix time (s), or with --clock sim the robot's simulated time (s); before it "
        "a script holds its first pose", metavar="S"))
    # A DAgger round's expert takes the robot over from a policy at a chosen moment; started then,
    # it took 3-8 s to open its session and compile its scene on a busy machine, so it is started
    # early and waits with everything ready. None: at once.
    take_over_at: float | None = field(default=None, metadata=opt(
        "a Unix time (s): open the session and the input, then wait until then to take the lease", metavar="T"))
    clock: str = field(default="wall", metadata=opt(
        "the input's clock: wall, or sim (the robot's simulated time: a script plays the same on a slow machine)",
        choices=("wall", "sim")))

    def __post_init__(self) -> None:
        if not 0 < self.rate_hz <= 2000:
            raise ValueError(f"--rate must be in (0, 2000] Hz, got {self.rate_hz}")
        if self.lease_wait_s < 0:
            raise ValueError(f"--lease-wait must be >= 0 s (0: until Ctrl-C), got {self.lease_wait_s:g}")
        if not 1 <= self.copies <= 4:
            raise ValueError(f"--copies must be 1 to 4, got {self.copies}")
        if not 0 <= self.source_id <= 0xFFFF:
            raise ValueError(f"--source-id must be in 0..65535, got {self.source_id}")
