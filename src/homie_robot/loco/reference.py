"""A squat reference: leg-target offsets that follow the height command, under the policy's actions.

Why: a HOMIE-format policy must output about +9 raw action units on the knees to hold a
deep squat (target = default + 0.25 x action). Our PPO run never found that far from
standing (32 M steps; the knees bent to 1.0 rad, HOMIE's to 2.5). With a reference, the
leg target is default + offset(h) + 0.25 x action, where offset(h) is a crouch for height h
and zero at the walking height: the policy then learns a residual (balance), not the whole
fold, and nothing changes while it walks.

h follows the height command at a bounded rate, so a jump of the pedal does not slam the
knees; the runner and the training env keep that one number of state and reset it to the
walking height. A profile without `[squat_reference]` (HOMIE's own) has no reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

POLICY_DT = 0.02  # the reference moves once per 50 Hz policy step


@dataclass(frozen=True)
class SquatReference:
    heights: np.ndarray  # [K] strictly decreasing height commands, heights[0] the walking height
    offsets: np.ndarray  # [K, A] leg-target offsets at those heights, offsets[0] all zero
    rate: float  # m/s the reference height may move

    @classmethod
    def from_table(cls, raw: dict, n_actions: int, where: str) -> "SquatReference":
        try:
            heights = np.array(raw["heights"], dtype=np.float64)
            offsets = np.array(raw["offsets"], dtype=np.float64)
            rate = float(raw["rate"])
        except KeyError as exc:
            raise ValueError(f"policy profile {where}: squat_reference is missing {exc.args[0]!r}") from None
        if heights.ndim != 1 or len(heights) < 2 or np.any(np.diff(heights) >= 0):
            raise ValueError(f"policy profile {where}: squat_reference.heights must decrease, at least 2 of them")
        if offsets.shape != (len(heights), n_actions):
            raise ValueError(f"policy profile {where}: squat_reference.offsets must be {len(heights)} rows of "
                             f"{n_actions} (one per height, one per action joint), got {offsets.shape}")
        if np.any(offsets[0] != 0):
            raise ValueError(f"policy profile {where}: squat_reference.offsets at the first (walking) height must be 0")
        if rate <= 0:
            raise ValueError(f"policy profile {where}: squat_reference.rate must be > 0")
        return cls(heights, offsets, rate)

    @property
    def top(self) -> float:
        """The walking height: where the offsets are zero and every episode starts."""
        return float(self.heights[0])

    def follow(self, current: np.ndarray, command: np.ndarray) -> np.ndarray:
        """The reference height one policy step later: toward the command, at most `rate` x dt."""
        step = self.rate * POLICY_DT
        target = np.clip(command, self.heights[-1], self.top)
        return current + np.clip(target - current, -step, step)

    def offset(self, height: np.ndarray) -> np.ndarray:
        """Leg-target offsets [N, A] for reference heights [N] (linear between table rows)."""
        h = np.clip(np.asarray(height, dtype=np.float64), self.heights[-1], self.top)
        x = -self.heights  # np.interp needs increasing x
        return np.stack([np.interp(-h, x, self.offsets[:, j]) for j in range(self.offsets.shape[1])], axis=-1)
