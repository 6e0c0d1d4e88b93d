"""Robot profiles: joint names, order, limits, default pose and gains, loaded from TOML.

A profile is data, not code: a new robot is a new `<name>.toml` beside this file. The
command packet's arm, hand and waist fields map onto the profile's joints by group, so
both the cockpit and the robot derive every index from here.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np

from homie_common.packet import HAND_MAX, N_ARMS, N_HANDS

GROUPS = ("leg", "waist", "arm", "hand")


@dataclass(frozen=True)
class JointSpec:
    name: str
    group: str
    lower: float
    upper: float
    default: float
    kp: float
    kd: float
    effort: float


@dataclass(frozen=True)
class LocoLimits:
    vx: tuple[float, float]
    vy: tuple[float, float]
    yaw_rate: tuple[float, float]
    height: tuple[float, float]
    default_height: float

    def lower(self) -> np.ndarray:
        return np.array([self.vx[0], self.vy[0], self.yaw_rate[0], self.height[0]])

    def upper(self) -> np.ndarray:
        return np.array([self.vx[1], self.vy[1], self.yaw_rate[1], self.height[1]])


@dataclass(frozen=True)
class RobotProfile:
    name: str
    model_package: str
    model_file: str
    pelvis_body: str
    imu_site: str
    foot_bodies: tuple[str, ...]
    standing_pelvis_height: float
    loco: LocoLimits
    joints: tuple[JointSpec, ...]
    hand_poses: dict[str, tuple[float, ...]]  # e.g. "left_closed": 7 angles, packet order
    arm_poses: dict[str, tuple[float, ...]]  # e.g. "reach": 14 angles, packet arm order

    @cached_property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    def indices(self, group: str) -> np.ndarray:
        return np.array([i for i, j in enumerate(self.joints) if j.group == group], dtype=np.intp)

    @cached_property
    def arm_idx(self) -> np.ndarray:
        return self.indices("arm")

    @cached_property
    def hand_idx(self) -> np.ndarray:
        return self.indices("hand")

    @cached_property
    def waist_yaw_idx(self) -> int:
        return self.joint_names.index("waist_yaw_joint")

    def _vector(self, attr: str) -> np.ndarray:
        return np.array([getattr(j, attr) for j in self.joints], dtype=np.float64)

    @cached_property
    def lower(self) -> np.ndarray:
        return self._vector("lower")

    @cached_property
    def upper(self) -> np.ndarray:
        return self._vector("upper")

    @cached_property
    def default_pose(self) -> np.ndarray:
        return self._vector("default")

    @cached_property
    def kp(self) -> np.ndarray:
        return self._vector("kp")

    @cached_property
    def kd(self) -> np.ndarray:
        return self._vector("kd")

    def hands_to_wire(self, q: np.ndarray) -> tuple[int, ...]:
        """Hand joint angles (rad, packet order) to the packet's 0..65535 over [lo, hi]."""
        lo, hi = self.lower[self.hand_idx], self.upper[self.hand_idx]
        n = np.rint((np.clip(q, lo, hi) - lo) / (hi - lo) * HAND_MAX)
        return tuple(int(v) for v in n)

    def hands_from_wire(self, n: tuple[int, ...] | np.ndarray) -> np.ndarray:
        lo, hi = self.lower[self.hand_idx], self.upper[self.hand_idx]
        return lo + (hi - lo) * (np.asarray(n, dtype=np.float64) / HAND_MAX)

    def validate(self) -> None:
        """Check what the packet layout relies on; raises ValueError naming the problem."""
        for j in self.joints:
            if j.group not in GROUPS:
                raise ValueError(f"{self.name}: joint {j.name} has unknown group {j.group!r}")
            if not j.lower < j.upper:
                raise ValueError(f"{self.name}: joint {j.name} has lower >= upper")
            if not j.lower <= j.default <= j.upper:
                raise ValueError(f"{self.name}: joint {j.name} default outside its limits")
        if len(self.arm_idx) != N_ARMS or len(self.hand_idx) != N_HANDS:
            raise ValueError(
                f"{self.name}: the v1 packet needs {N_ARMS} arm and {N_HANDS} hand joints, "
                f"profile has {len(self.arm_idx)} and {len(self.hand_idx)}"
            )
        if "waist_yaw_joint" not in self.joint_names:
            raise ValueError(f"{self.name}: no waist_yaw_joint")
        half = N_HANDS // 2
        for pose, values in self.hand_poses.items():
            side = pose.split("_", 1)[0]
            if side not in ("left", "right") or len(values) != half:
                raise ValueError(f"{self.name}: hand pose {pose} must be left_*/right_* with {half} values")
            idx = self.hand_idx[:half] if side == "left" else self.hand_idx[half:]
            if np.any(np.array(values) < self.lower[idx]) or np.any(np.array(values) > self.upper[idx]):
                raise ValueError(f"{self.name}: hand pose {pose} is outside the joint limits")
        for pose, values in self.arm_poses.items():
            a = np.array(values)
            if a.size != N_ARMS or np.any(a < self.lower[self.arm_idx]) or np.any(a > self.upper[self.arm_idx]):
                raise ValueError(f"{self.name}: arm pose {pose} needs {N_ARMS} values within the joint limits")


def _joint(raw: dict) -> JointSpec:
    numbers = {k: float(v) for k, v in raw.items() if k not in ("name", "group")}
    return JointSpec(name=raw["name"], group=raw["group"], **numbers)


def load_profile(name_or_path: str | Path) -> RobotProfile:
    """Load a bundled profile by name (`g1`) or any profile TOML by path."""
    path = Path(name_or_path)
    if path.suffix == ".toml":
        try:
            text = path.read_text()
        except OSError as exc:
            raise ValueError(f"robot profile {path}: {exc.strerror or exc}") from None
    else:
        try:
            text = resources.files(__package__).joinpath(f"{name_or_path}.toml").read_text()
        except FileNotFoundError:
            raise ValueError(f"no robot profile named {name_or_path!r}") from None
    try:
        return _parse(tomllib.loads(text))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"robot profile {name_or_path}: not TOML ({exc})") from None
    except KeyError as exc:
        raise ValueError(f"robot profile {name_or_path}: missing {exc.args[0]!r}") from None
    except (TypeError, AttributeError) as exc:
        raise ValueError(f"robot profile {name_or_path}: a value has the wrong type ({exc})") from None


def _parse(raw: dict) -> RobotProfile:
    loco = raw["loco_limits"]
    profile = RobotProfile(
        name=raw["name"],
        model_package=raw["model_package"],
        model_file=raw["model_file"],
        pelvis_body=raw["pelvis_body"],
        imu_site=raw["imu_site"],
        foot_bodies=tuple(raw.get("foot_bodies", ())),
        standing_pelvis_height=float(raw["standing_pelvis_height"]),
        loco=LocoLimits(
            vx=tuple(loco["vx"]),
            vy=tuple(loco["vy"]),
            yaw_rate=tuple(loco["yaw_rate"]),
            height=tuple(loco["height"]),
            default_height=float(loco["default_height"]),
        ),
        joints=tuple(_joint(j) for j in raw["joint"]),
        hand_poses={k: tuple(float(x) for x in v) for k, v in raw.get("hand_poses", {}).items()},
        arm_poses={k: tuple(float(x) for x in v) for k, v in raw.get("arm_poses", {}).items()},
    )
    profile.validate()
    return profile
