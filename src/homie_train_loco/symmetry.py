"""Mirroring about the robot's x-z plane, as signed permutations of the vectors it touches.

A mirror is an index array `perm` and a sign array `sign`: mirror(x) = x[..., perm] * sign.
Left and right joints swap; joints that turn about x or z (roll, yaw) change sign; in the
command, vy and the yaw rate change sign; in angular velocity x and z; in gravity y. A gait
clock's phase moves half a period (the other foot's stance), so its sin and cos change sign.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from homie_robot.loco.profile import PolicyProfile


@dataclass(frozen=True)
class Mirror:
    perm: np.ndarray
    sign: np.ndarray

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return x[..., self.perm] * self.sign

    def torch(self, device: str | torch.device = "cpu") -> TorchMirror:
        return TorchMirror(torch.as_tensor(self.perm, device=device),
                           torch.as_tensor(self.sign, dtype=torch.float32, device=device))

    def __add__(self, other: Mirror) -> Mirror:
        """Concatenation: this mirror on the first block, `other` on the next."""
        return Mirror(np.concatenate([self.perm, other.perm + len(self.perm)]), np.concatenate([self.sign, other.sign]))

    def repeat(self, n: int) -> Mirror:
        out = self
        for _ in range(n - 1):
            out = out + self
        return out


@dataclass(frozen=True)
class TorchMirror:
    perm: torch.Tensor
    sign: torch.Tensor

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return x[..., self.perm] * self.sign


def partner(name: str) -> str:
    if name.startswith("left_"):
        return "right_" + name[len("left_"):]
    if name.startswith("right_"):
        return "left_" + name[len("right_"):]
    return name


def joint_mirror(names: tuple[str, ...] | list[str]) -> Mirror:
    """Swap each joint with its other-side partner; roll and yaw joints turn the other way."""
    names = list(names)
    perm = np.array([names.index(partner(n)) for n in names])
    sign = np.array([-1.0 if ("roll" in n or "yaw" in n) else 1.0 for n in names])
    return Mirror(perm, sign)


def fixed(signs: list[float]) -> Mirror:
    return Mirror(np.arange(len(signs)), np.array(signs, dtype=float))


COMMAND = fixed([1.0, -1.0, -1.0, 1.0])  # vx, vy, yaw rate, height
ANG_VEL = fixed([-1.0, 1.0, -1.0])
GRAVITY = fixed([1.0, -1.0, 1.0])
LIN_VEL = fixed([1.0, -1.0, 1.0])
GAIT = fixed([-1.0, -1.0])  # sin, cos of the phase, half a period on


def frame_mirror(p: PolicyProfile) -> Mirror:
    """One observation frame: [command, ω, g, q, dq, last action(, gait clock)]."""
    joints, actions = joint_mirror(p.joints), joint_mirror(p.actions)
    m = COMMAND + ANG_VEL + GRAVITY + joints + joints + actions
    return m + GAIT if p.gait_period_s > 0 else m


def history_mirror(p: PolicyProfile) -> Mirror:
    return frame_mirror(p).repeat(p.history)


def action_mirror(p: PolicyProfile) -> Mirror:
    return joint_mirror(p.actions)


def critic_mirror(p: PolicyProfile) -> Mirror:
    """Critic input: a clean frame plus the true base velocity (body frame)."""
    return frame_mirror(p) + LIN_VEL
