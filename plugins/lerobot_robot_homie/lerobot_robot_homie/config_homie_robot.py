"""`--robot.type=homie`: which homie robot, where, and what it sees."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.robots.config import RobotConfig


@RobotConfig.register_subclass("homie")
@dataclass(kw_only=True)
class HomieRobotConfig(RobotConfig):
    robot: str = "g1a"  # the homie robot id
    connect: str = "tcp/127.0.0.1:7447"  # its Zenoh endpoint (or a router's)
    profile: str = "g1"  # homie robot profile: joint names and limits
    camera: str | None = "head"  # a homie camera id whose frames are the observation's image; None: no image
    width: int = 640  # the image in the observation (frames of another size are resized)
    height: int = 480
    name: str = "lerobot"  # shown to other operators as the lease holder
    source_id: int | None = None  # default: a random one
    lease_wait_s: float = 10.0
