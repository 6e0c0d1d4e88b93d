"""The attachment of docs/protocol.md's video frame: round trip and every way to be wrong."""

from __future__ import annotations

import msgpack
import pytest

from homie_common.frames import FrameMeta


def test_round_trip_with_and_without_stage_stamps():
    full = FrameMeta(7, 1_700_000_000_000_000_000, 640, 480, "head", 1, 2, 3)
    assert FrameMeta.from_bytes(full.to_bytes()) == full
    bare = FrameMeta(0, 5, 320, 240, "wrist")
    assert FrameMeta.from_bytes(bare.to_bytes()) == bare
    assert set(msgpack.unpackb(bare.to_bytes())) == {"seq", "t_capture_ns", "width", "height", "camera"}


@pytest.mark.parametrize(
    "data, message",
    [
        (b"\xc1", "not msgpack"),
        (msgpack.packb([1, 2]), "not a map"),
        (msgpack.packb({"seq": 1, "t_capture_ns": 1, "width": 2, "height": 2}), "no 'camera'"),
        (msgpack.packb({"seq": -1, "t_capture_ns": 1, "width": 2, "height": 2, "camera": "h"}), "'seq'"),
        (msgpack.packb({"seq": 1, "t_capture_ns": 1.5, "width": 2, "height": 2, "camera": "h"}), "'t_capture_ns'"),
        (msgpack.packb({"seq": 1, "t_capture_ns": 1, "width": True, "height": 2, "camera": "h"}), "'width'"),
        (msgpack.packb({"seq": 1, "t_capture_ns": 1, "width": 0, "height": 2, "camera": "h"}), "empty"),
        (msgpack.packb({"seq": 1, "t_capture_ns": 1, "width": 2, "height": 2, "camera": 3}), "'camera'"),
    ],
)
def test_bad_attachments_are_refused_with_the_reason(data, message):
    with pytest.raises(ValueError, match=message):
        FrameMeta.from_bytes(data)
