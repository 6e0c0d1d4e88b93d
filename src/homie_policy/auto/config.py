"""What π_auto's sender needs that a cockpit's does not: the one place those defaults live.

`homie-policy` drives the robot through the cockpit's own `Driver`, so its options are
`DriveConfig`'s; only where a policy wants another default does this subclass say so.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from homie_cli.options import opt
from homie_drive.config import DriveConfig


@dataclass
class PolicyDriveConfig(DriveConfig):
    # The policy infers at 10 Hz and plays its action chunk between: 50 packets a second carry that
    # motion smoothly, and a cockpit's 250 would only repeat it.
    rate_hz: float = field(default=50.0, metadata=opt("packets per second", flag="--rate", unit="Hz"))
    name: str = "pi_auto"
    # A policy started beside a robot that is still coming up waits a while, then says so and exits,
    # so an unattended evaluation never hangs on a robot that never came.
    lease_wait_s: float = field(default=10.0, metadata=opt(
        "how long to wait for the robot, 0 = until Ctrl-C", flag="--lease-wait", unit="s"))
    auto: bool = True  # SOURCE_AUTO on every packet: an operator may take over
    # A script's clock: the policy keeps its own (driver.py: from when the robot follows it), so
    # these are not its options.
    start_at: float | None = None
    clock: str = "wall"
    take_over_at: float | None = None  # a DAgger round's expert's; a policy takes the lease when started
