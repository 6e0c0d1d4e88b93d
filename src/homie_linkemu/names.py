"""Who is who on one emulated link: namespace names, addresses, directions.

Everything derives from a prefix and a subnet index (`hm`, 77 -> `hm_cockpit`
10.77.0.1 and `hm_robot` 10.77.0.2) so two emulators never share a name.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from .rundir import check_prefix


class Direction(str, Enum):
    """The two lanes; each has its own profile, cut switch and counters."""

    C2R = "cockpit_to_robot"
    R2C = "robot_to_cockpit"


def directions(which: str | Direction | None) -> list[str]:
    """None/'both' -> both; also accepts 'c2r'/'r2c' and the full names."""
    if which is None or which == "both":
        return [d.value for d in Direction]
    short = {"c2r": Direction.C2R.value, "r2c": Direction.R2C.value}
    value = which.value if isinstance(which, Direction) else short.get(which, which)
    if value not in {d.value for d in Direction}:
        raise ValueError(f"direction {which!r}: use c2r, r2c or both")
    return [value]


@dataclass(frozen=True)
class LinkNames:
    """Namespace names and addresses of one emulator."""

    prefix: str = "hm"
    subnet: int = 77

    def __post_init__(self) -> None:
        check_prefix(self.prefix)
        if not 0 <= self.subnet <= 255:
            raise ValueError(f"subnet index must be 0..255, got {self.subnet}")

    @property
    def cockpit_ns(self) -> str:
        return f"{self.prefix}_cockpit"

    @property
    def robot_ns(self) -> str:
        return f"{self.prefix}_robot"

    @property
    def cockpit_addr(self) -> str:
        return f"10.{self.subnet}.0.1"

    @property
    def robot_addr(self) -> str:
        return f"10.{self.subnet}.0.2"

    def ns(self, role: str) -> str:
        """'cockpit'/'robot' or a full namespace name of this emulator -> namespace name."""
        table = {"cockpit": self.cockpit_ns, "robot": self.robot_ns}
        if role in table:
            return table[role]
        if role in table.values():
            return role
        raise ValueError(f"namespace {role!r}: use cockpit, robot, {self.cockpit_ns} or {self.robot_ns}")

    def addr(self, role: str) -> str:
        return self.cockpit_addr if self.ns(role) == self.cockpit_ns else self.robot_addr
