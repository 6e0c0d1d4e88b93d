"""What the emulated arms do: joint angles over time, through each servo horn, to raw counts.

A motion is any callable `t -> sequence of raw Present Position counts`, one per emulated
servo, with `t` in seconds since the emulator started. `HornModel` is the inverse of the
exoskeleton's angle formula `q = s·(p + n·π/2) + τ`, so a test can say "the operator holds
this pose" and the emulator answers with the counts a servo mounted with offset n and
sign s would report.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

COUNTS_PER_TURN = 4096
RAD_PER_COUNT = 2.0 * math.pi / COUNTS_PER_TURN

Motion = Callable[[float], Sequence[int]]
JointMotion = Callable[[float], Sequence[float]]


def rad_to_counts(p: float) -> int:
    return round(p / RAD_PER_COUNT)


@dataclass(frozen=True)
class HornModel:
    """How each servo sits on its joint: n quarter turns of horn offset and a sign s = ±1."""

    n: tuple[int, ...]
    s: tuple[int, ...]
    tau: tuple[float, ...] | None = None

    @classmethod
    def identity(cls, joints: int = 14) -> HornModel:
        return cls((0,) * joints, (1,) * joints)

    def counts(self, q: Sequence[float]) -> list[int]:
        """Raw counts for joint angles q: p = s·(q − τ) − n·π/2, since s² = 1."""
        tau = self.tau or (0.0,) * len(self.n)
        return [rad_to_counts(s * (qi - ti) - n * math.pi / 2) for qi, n, s, ti in zip(q, self.n, self.s, tau)]


def through_horns(joints: JointMotion, horns: HornModel) -> Motion:
    """A raw-count motion from a joint-angle motion."""
    return lambda t: horns.counts(joints(t))


def hold(q: Sequence[float]) -> JointMotion:
    q = tuple(q)
    return lambda t: q


def fixed_counts(counts: Sequence[int]) -> Motion:
    c = tuple(counts)
    return lambda t: c


# The built-in demo: both arms wave slowly around the G1 zero pose (upper arms down,
# forearms forward), mirrored left/right, well inside every joint's range.
_WAVE_AMPLITUDE = (0.5, 0.4, 0.3, 0.5, 0.4, 0.3, 0.3)  # rad, G1 arm order, one arm
_WAVE_CENTRE = (-0.4, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0)
_MIRROR = (1, -1, -1, 1, -1, 1, -1)  # pitch-type joints keep their sign on the right arm


def wave(period_s: float = 6.0) -> JointMotion:
    """14 joint angles (rad, G1 arm order) of two arms waving with a `period_s` cycle."""

    def q(t: float) -> list[float]:
        out = []
        for side in (1, 0):
            for k in range(7):
                phase = 2 * math.pi * t / period_s + 0.6 * k + (0.0 if side else math.pi / 3)
                v = _WAVE_CENTRE[k] + _WAVE_AMPLITUDE[k] * math.sin(phase)
                out.append(v if side else _MIRROR[k] * v)
        return out

    return q
