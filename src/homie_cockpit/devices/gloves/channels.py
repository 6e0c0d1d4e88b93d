"""The glove's 15 channels, in frame order, with the paper's angle range and sensor span of each.

Per finger (thumb, index, middle, ring, pinky): `tip` (α, tip pitch), `pad` (β, pad
pitch), `yaw` (γ, pad yaw). A frame's 15 u16 values come in exactly this order. The
ranges and spans are HOMIE's (docs/paper.md "Glove ranges"): e.g. a thumb's tip covers 65° in
about 528 sensor counts, so a channel moves only 400-1100 of the ADC's 4096.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

FINGERS = ("thumb", "index", "middle", "ring", "pinky")
DOFS = ("tip", "pad", "yaw")
N_CHANNELS = len(FINGERS) * len(DOFS)
ADC_MAX = 4095


@dataclass(frozen=True)
class ChannelSpec:
    name: str  # e.g. "thumb_tip"
    finger: str
    dof: str
    range_deg: float  # the joint's travel from open (0) to closed or spread (range)
    span_counts: int  # about how far the reading moves over that travel

    @property
    def range_rad(self) -> float:
        return math.radians(self.range_deg)


_PAPER = {  # finger -> (tip, pad, yaw) as (degrees, counts)
    "thumb": ((65, 528), (100, 1024), (90, 832)),
    "index": ((70, 928), (90, 1072), (40, 512)),
    "middle": ((70, 928), (90, 1072), (40, 512)),
    "ring": ((70, 928), (90, 1072), (40, 512)),
    "pinky": ((70, 880), (90, 1136), (45, 416)),
}

CHANNELS: tuple[ChannelSpec, ...] = tuple(
    ChannelSpec(f"{finger}_{dof}", finger, dof, float(deg), counts)
    for finger in FINGERS
    for dof, (deg, counts) in zip(DOFS, _PAPER[finger])
)
CHANNEL_NAMES: tuple[str, ...] = tuple(c.name for c in CHANNELS)
INDEX = {name: i for i, name in enumerate(CHANNEL_NAMES)}
YAW_CHANNELS = tuple(i for i, c in enumerate(CHANNELS) if c.dof == "yaw")
