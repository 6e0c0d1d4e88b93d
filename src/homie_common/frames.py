"""The video frame's attachment (docs/protocol.md "Video frame"): a msgpack map beside the JPEG.

Required: `seq` (per publisher, +1 per published frame, so a gap is a frame lost after
encoding), `t_capture_ns`, `width`, `height`, `camera`. homie also sends per-stage wall
clock stamps, all optional for a reader: `t_encode_start_ns` (the encoder took the frame),
`t_encoded_ns` (the JPEG was ready, just before the put) and, where the source knows
it, `t_source_ns` (what the image shows: the simulator state's t_ns). So t_encode_start -
t_capture is waiting, t_encoded - t_encode_start is JPEG time, and a receiver's own clock
minus t_encoded is transport plus its decoding.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import msgpack

from homie_common.wire import unpack_map

_REQUIRED_INT = ("seq", "t_capture_ns", "width", "height")
_OPTIONAL_INT = ("t_encode_start_ns", "t_encoded_ns", "t_source_ns")


@dataclass(frozen=True)
class FrameMeta:
    seq: int
    t_capture_ns: int
    width: int
    height: int
    camera: str
    t_encode_start_ns: int | None = None
    t_encoded_ns: int | None = None
    t_source_ns: int | None = None

    def to_bytes(self) -> bytes:
        return msgpack.packb({k: v for k, v in asdict(self).items() if v is not None})

    @classmethod
    def from_bytes(cls, data: bytes) -> FrameMeta:
        """Parse and check an attachment; ValueError says what is wrong."""
        m = unpack_map(data, "attachment")
        for k in (*_REQUIRED_INT, "camera"):
            if k not in m:
                raise ValueError(f"attachment has no {k!r}")
        for k in (*_REQUIRED_INT, *_OPTIONAL_INT):
            v = m.get(k)
            if v is not None and (not isinstance(v, int) or isinstance(v, bool) or v < 0):
                raise ValueError(f"attachment {k!r} must be a non-negative integer, got {v!r}")
        if not isinstance(m["camera"], str):
            raise ValueError(f"attachment 'camera' must be a string, got {m['camera']!r}")
        if m["width"] == 0 or m["height"] == 0:
            raise ValueError(f"attachment size {m['width']}x{m['height']} is empty")
        return cls(**{k: m.get(k) for k in (*_REQUIRED_INT, "camera", *_OPTIONAL_INT)})
