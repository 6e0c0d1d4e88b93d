"""Zenoh key expressions of docs/protocol.md; every robot lives under its own prefix."""

from __future__ import annotations

import re
from dataclasses import dataclass

ROOT = "homie"
_ID = re.compile(r"^[a-z0-9_-]+$")


def check_id(kind: str, value: str) -> str:
    """Refuse ids that would break a key expression (docs/protocol.md: `[a-z0-9_-]+`)."""
    if not _ID.match(value):
        raise ValueError(f"{kind} id {value!r} must match [a-z0-9_-]+")
    return value


@dataclass(frozen=True)
class RobotKeys:
    """The keys of one robot, e.g. `RobotKeys("g1a").cmd == "homie/g1a/cmd"`."""

    robot: str

    def __post_init__(self) -> None:
        check_id("robot", self.robot)

    @property
    def prefix(self) -> str:
        return f"{ROOT}/{self.robot}"

    @property
    def cmd(self) -> str:
        return f"{self.prefix}/cmd"

    @property
    def state(self) -> str:
        return f"{self.prefix}/state"

    @property
    def lease(self) -> str:
        return f"{self.prefix}/lease"

    @property
    def lease_events(self) -> str:
        """Every change of holder, published by the robot (msgpack {holder, epoch, name, why, t_ns})."""
        return f"{self.prefix}/lease/events"

    @property
    def sim_state(self) -> str:
        """Simulator only: the full MuJoCo qpos each tick, so other processes can render the scene."""
        return f"{self.prefix}/sim/state"

    def video(self, camera: str) -> str:
        return f"{self.prefix}/video/{check_id('camera', camera)}"

    def alive(self, role: str, instance: str) -> str:
        return f"{self.prefix}/alive/{check_id('role', role)}/{check_id('instance', instance)}"

    @property
    def alive_all(self) -> str:
        return f"{self.prefix}/alive/**"


def source_instance(source_id: int) -> str:
    """Liveliness instance of a commanding process: its source_id in decimal.

    The robot finds the lease holder's token by this name, so a holder that dies
    (token gone) loses the lease without any message of its own.
    """
    return str(int(source_id))


ALIVE_ANYWHERE = "homie/*/alive/**"  # every robot's, cockpit's and camera's token on the network


def parse_alive(key: str) -> tuple[str, str, str] | None:
    """(robot, role, instance) of `homie/<robot>/alive/<role>/<instance>`; None for another key."""
    parts = str(key).split("/")
    if len(parts) != 5 or parts[0] != "homie" or parts[2] != "alive":
        return None
    return parts[1], parts[3], parts[4]


def instance_of(alive_key: str) -> str:
    """The `<instance>` chunk of `homie/<robot>/alive/<role>/<instance>`."""
    return alive_key.rsplit("/", 1)[-1]
