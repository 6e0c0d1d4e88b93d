"""Decoding the msgpack maps every message on the bus is made of."""

from __future__ import annotations

from typing import Any

import msgpack


def unpack_map(data: bytes, what: str) -> dict[str, Any]:
    """The map in `data`; ValueError naming `what` when it is not msgpack or not a map."""
    try:
        m = msgpack.unpackb(data, raw=False)
    except Exception as exc:
        raise ValueError(f"{what} is not msgpack: {exc}") from None
    if not isinstance(m, dict):
        raise ValueError(f"{what} is a {type(m).__name__}, not a map")
    return m
