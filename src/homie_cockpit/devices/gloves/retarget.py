"""Glove flexion -> robot hand joint targets, from a hand-profile table.

The intermediate is hand-agnostic: per glove, 15 flexion fractions (0 = the open pose,
1 = closed or spread; the calibrated angle over its paper range). A hand profile
(`hands/<name>.toml`, or any TOML by path) says, per robot joint: which glove drives it,
which channels (their mean), and the joint angle at flexion 0 and 1. Mirrored hands,
different motor orders and closing directions are rows of the table, and the cockpit
places each joint by its name in the robot profile, never by its place in a list.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np

from homie_cockpit.devices.gloves.channels import INDEX, N_CHANNELS

SIDES = ("left", "right")


class HandProfileError(ValueError):
    """A hand table that cannot be used; the message says which row and why."""


@dataclass(frozen=True)
class HandJoint:
    name: str
    side: str
    sources: tuple[int, ...]  # glove channel indices, averaged
    open: float  # rad at flexion 0
    closed: float  # rad at flexion 1


@dataclass(frozen=True)
class CommandScale:
    """A hand whose driver takes normalized integers (Inspire: 1000 open .. 0 closed)."""

    open: int
    closed: int


@dataclass(frozen=True)
class HandProfile:
    name: str
    description: str
    joints: tuple[HandJoint, ...]
    command: CommandScale | None = None

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @cached_property
    def _mix(self) -> np.ndarray:
        """(joints × 30) averaging weights over [left glove, right glove] channels."""
        w = np.zeros((len(self.joints), 2 * N_CHANNELS))
        for i, j in enumerate(self.joints):
            base = 0 if j.side == "left" else N_CHANNELS
            for s in j.sources:
                w[i, base + s] += 1.0 / len(j.sources)
        return w

    @cached_property
    def _open(self) -> np.ndarray:
        return np.array([j.open for j in self.joints])

    @cached_property
    def _travel(self) -> np.ndarray:
        return np.array([j.closed - j.open for j in self.joints])

    def flexion(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Each joint's flexion in [0, 1] (table order), from the two gloves' 15 fractions."""
        return np.clip(self._mix @ np.concatenate((left, right)), 0.0, 1.0)

    def targets(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Joint angles (rad, table order)."""
        return self._open + self.flexion(left, right) * self._travel

    def commands(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Driver integers (table order) for a hand with a `[command]` scale."""
        if self.command is None:
            raise HandProfileError(f"hand {self.name} has no [command] scale")
        c = self.command
        return np.rint(c.open + self.flexion(left, right) * (c.closed - c.open)).astype(int)

    def order_for(self, names: list[str] | tuple[str, ...]) -> np.ndarray:
        """Indices into this table for the joints `names` (a robot profile's hand joints, in order)."""
        missing = [n for n in names if n not in self.joint_names]
        if missing:
            raise HandProfileError(f"hand {self.name} does not drive the robot's hand joints {missing}")
        return np.array([self.joint_names.index(n) for n in names], dtype=np.intp)


def _joint(raw: dict, where: str) -> HandJoint:
    try:
        name, side = str(raw["name"]), str(raw["side"])
        sources = tuple(INDEX[s] for s in raw["from"])
        joint = HandJoint(name, side, sources, float(raw["open"]), float(raw["closed"]))
    except KeyError as e:
        raise HandProfileError(f"{where}: missing or unknown {e} (channels: {', '.join(INDEX)})") from None
    if side not in SIDES or not sources or any(not 0 <= s < N_CHANNELS for s in sources):
        raise HandProfileError(f"{where}: side must be left or right, and `from` at least one glove channel")
    return joint


def parse_hand(text: str, source: str = "hand profile") -> HandProfile:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise HandProfileError(f"{source}: {e}") from None
    joints = tuple(_joint(j, f"{source} joint {k}") for k, j in enumerate(raw.get("joint", [])))
    if not joints:
        raise HandProfileError(f"{source}: no [[joint]] rows")
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise HandProfileError(f"{source}: a joint appears twice")
    cmd = raw.get("command")
    command = CommandScale(int(cmd["open"]), int(cmd["closed"])) if cmd else None
    return HandProfile(str(raw.get("name", source)), str(raw.get("description", "")), joints, command)


def load_hand(name_or_path: str | Path) -> HandProfile:
    """A bundled hand by name (`dex3_1`, `inspire_rh56`) or any hand table by path."""
    path = Path(name_or_path)
    if path.suffix == ".toml":
        return parse_hand(path.read_text(), str(path))
    try:
        text = resources.files(__package__).joinpath("hands", f"{name_or_path}.toml").read_text()
    except FileNotFoundError:
        raise HandProfileError(f"no hand profile named {name_or_path!r} (bundled: {', '.join(bundled_hands())})") from None
    return parse_hand(text, f"{name_or_path}.toml")


def bundled_hands() -> list[str]:
    return sorted(p.name[:-5] for p in resources.files(__package__).joinpath("hands").iterdir() if p.name.endswith(".toml"))
