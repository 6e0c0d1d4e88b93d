"""The exoskeleton angle formula `q = s·(p + n·π/2) + τ` and its start-up check.

p is Present Position read as signed int32, 4096 counts per turn. n counts the quarter
turns between the servo horn's zero and the joint's zero (the horn has four holes), s is
the servo's direction relative to the G1 joint's, τ a fine offset (0 in HOMIE). With
torque off Present Position counts multi-turn but restarts inside one turn at power-up,
so a stored n holds across power cycles, unless the horn slipped or the servo came up one
turn away; `AngleMap.check` catches both by comparing against the start pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from homie_cockpit.devices.dynamixel.errors import CalibrationMismatch

COUNTS_PER_TURN = 4096
RAD_PER_COUNT = 2.0 * math.pi / COUNTS_PER_TURN
QUARTER = math.pi / 2

# The 14 arm joints in homie's packet order (G1 order, left arm then right).
JOINT_NAMES: tuple[str, ...] = tuple(
    f"{side}_{j}_joint"
    for side in ("left", "right")
    for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")
)
N_JOINTS = len(JOINT_NAMES)


def signed32(v: int) -> int:
    """The SDK hands back Present Position unsigned; the register is a signed int32."""
    v &= 0xFFFFFFFF
    return v - (1 << 32) if v & 0x80000000 else v


@dataclass(frozen=True)
class AngleMap:
    """Per joint n, s and τ, plus the start pose the operator holds when the exo starts."""

    n: tuple[int, ...]
    s: tuple[int, ...]
    tau: tuple[float, ...]
    start_pose: tuple[float, ...] | None = None  # rad; None: no start-up check

    @classmethod
    def identity(cls, joints: int = N_JOINTS) -> AngleMap:
        return cls((0,) * joints, (1,) * joints, (0.0,) * joints)

    def __post_init__(self) -> None:
        if not len(self.n) == len(self.s) == len(self.tau):
            raise ValueError("n, s and tau need one value per joint")
        if any(s not in (1, -1) for s in self.s):
            raise ValueError(f"s must be +1 or -1 per joint, got {self.s}")

    def angles(self, counts: np.ndarray) -> np.ndarray:
        p = np.asarray(counts, dtype=np.float64) * RAD_PER_COUNT
        return np.asarray(self.s) * (p + np.asarray(self.n) * QUARTER) + np.asarray(self.tau)

    def offsets_now(self, counts: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """The n each joint would need for `counts` to read as `pose` (nearest quarter turn)."""
        p = np.asarray(counts, dtype=np.float64) * RAD_PER_COUNT
        return np.rint((np.asarray(self.s) * (np.asarray(pose) - np.asarray(self.tau)) - p) / QUARTER).astype(int)

    def check(self, counts: np.ndarray, names: tuple[str, ...] = JOINT_NAMES) -> None:
        """Raise CalibrationMismatch naming every joint more than 45° from the start pose."""
        if self.start_pose is None:
            return
        pose = np.asarray(self.start_pose)
        n_now = self.offsets_now(counts, pose)
        err = self.angles(counts) - pose
        bad = [i for i in range(len(self.n)) if n_now[i] != self.n[i]]
        if not bad:
            return
        lines = []
        for i in bad:
            steps = int(n_now[i] - self.n[i])
            why = "a full turn: the servo came up one turn away" if abs(steps) % 4 == 0 else "the horn may have slipped"
            lines.append(
                f"{names[i]} reads {math.degrees(err[i]):+.0f}° from the start pose "
                f"(n would be {n_now[i]}, calibrated {self.n[i]}; {why})"
            )
        raise CalibrationMismatch(
            "refusing to engage: " + "; ".join(lines)
            + ". Hold the start pose (pose 1) and restart, or recalibrate.",
            [names[i] for i in bad],
        )
