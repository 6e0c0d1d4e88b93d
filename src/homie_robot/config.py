"""Typed configuration of the robot service: the one place its defaults live; the command line is built from it."""

from __future__ import annotations

from dataclasses import dataclass, field

from homie_cli.options import opt
from homie_robot.supervisor import SafetyConfig


@dataclass
class RobotServiceConfig:
    robot: str = "g1a"
    profile: str = field(default="g1", metadata=opt("robot profile name or TOML path"))
    backend: str = "sim"
    control_hz: float = 50.0
    speed: float = field(default=1.0, metadata=opt("sim: run this many times faster than real time", metavar="FACTOR"))
    safety: SafetyConfig = field(default_factory=SafetyConfig)  # stop levels, engage gate, lease silence
    upper_body_max_vel: float = field(default=3.0, metadata=opt("upper-body target velocity limit", flag="--max-vel",
                                                                unit="rad/s"))
    hand_max_vel: float = 10.0  # rad/s, slew limit on hand targets
    arms_at_physics_rate: bool = field(default=True, metadata=opt(
        "sim: arm, hand and waist targets reach the PD before every physics step; off: once per control tick "
        "(50 Hz), the old path, for comparison"))
    # The G1's model steps at 500 Hz, the rate of its low-level command. At 1 kHz the simulated PD
    # outpaces a 500 Hz cockpit two to one, so packets taken in turn (below) drain at once instead of
    # queueing; it costs the robot service about 0.04 of a core (docs/benchmarks.md).
    physics_hz: float = field(default=1000.0, metadata=opt(
        "sim: physics steps per second, the rate the simulated motors' PD runs at", unit="Hz"))
    arm_catch_up_ms: float = field(default=20.0, metadata=opt(
        "with arm targets at the physics rate: a packet that came while the PD loop was a step behind still reaches "
        "the PD, in turn, if it is younger than this and the PD steps at least 1.5 times as often as packets arrive "
        "(else a queue would never drain); older ones are overtaken by the newest (0: only the newest packet is "
        "ever applied)", unit="ms"))
    harness: bool = True  # sim only: elastic band holding the pelvis up
    policy: str | None = None  # π_loco checkpoint; None: legs hold the default pose
    policy_profile: str | None = None  # default: <checkpoint>.toml beside it, else homie_g1
    allow_torchscript: bool = field(default=False, metadata=opt(
        "let --policy be a TorchScript file (.pt, .ts): a program that runs as it loads; only from a source you trust"))
    rt_priority: int = field(default=10, metadata=opt("SCHED_FIFO priority of the communication threads, 0 = off"))
    accept_unauthenticated: bool = field(default=False, metadata=opt(
        "also accept v1 command packets (a CRC, no tag): then anyone who can publish on the command key can "
        "drive by copying the holder's id and epoch from a state message"))

    def __post_init__(self) -> None:
        if not self.speed > 0:
            raise ValueError(f"--speed must be positive, got {self.speed}")
        if not self.control_hz > 0:
            raise ValueError(f"control rate must be positive, got {self.control_hz}")
        if not self.physics_hz >= self.control_hz:
            raise ValueError(f"--physics-hz must be at least the control rate ({self.control_hz:g} Hz), "
                             f"got {self.physics_hz:g}")
        if not self.arm_catch_up_ms >= 0:
            raise ValueError(f"--arm-catch-up-ms must be 0 or more, got {self.arm_catch_up_ms:g}")
