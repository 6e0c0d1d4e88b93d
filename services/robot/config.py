"""Typed configuration of the robot service; the command line fills it."""

from __future__ import annotations

from dataclasses import dataclass, field

from homie_robot.supervisor import SafetyConfig


@dataclass
class RobotServiceConfig:
    robot: str = "g1a"
    profile: str = "g1"
    backend: str = "sim"
    control_hz: float = 50.0
    speed: float = 1.0  # sim only: wall-clock ticks run `speed` times faster than real time
    safety: SafetyConfig = field(default_factory=SafetyConfig)  # stop levels, engage gate, lease silence
    upper_body_max_vel: float = 3.0  # rad/s, slew limit on arm and waist targets
    hand_max_vel: float = 10.0  # rad/s, slew limit on hand targets
    harness: bool = True  # sim only: elastic band holding the pelvis up
    policy: str | None = None  # π_loco checkpoint; None: legs hold the default pose
    policy_profile: str | None = None  # default: <checkpoint>.toml beside it, else homie_g1
    rt_priority: int = 10  # SCHED_FIFO for communication threads; 0 = off (homie_common.realtime)

    def __post_init__(self) -> None:
        if not self.speed > 0:
            raise ValueError(f"--speed must be positive, got {self.speed}")
        if not self.control_hz > 0:
            raise ValueError(f"control rate must be positive, got {self.control_hz}")
