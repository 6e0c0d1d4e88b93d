"""Malformed bus messages give a ValueError that names the message, never another exception."""

from __future__ import annotations

import msgpack
import pytest

from homie_common.frames import FrameMeta
from homie_common.lease import LeaseReply, LeaseRequest
from homie_common.state import RobotState
from homie_common.wire import unpack_map

BAD = [b"\xc1", msgpack.packb([1, 2]), msgpack.packb("ok"), b""]


@pytest.mark.parametrize("data", BAD)
def test_unpack_map_names_what_it_was_given(data):
    with pytest.raises(ValueError, match="lease reply"):
        unpack_map(data, "lease reply")


@pytest.mark.parametrize("parse", [FrameMeta.from_bytes, LeaseRequest.from_bytes, LeaseReply.from_bytes,
                                   RobotState.from_bytes])
@pytest.mark.parametrize("data", BAD + [msgpack.packb({"ok": "yes"}), msgpack.packb({"ok": True, "epoch": "x"})])
def test_every_parser_rejects_garbage_with_value_error(parse, data):
    with pytest.raises(ValueError):
        parse(data)


def test_a_good_lease_reply_still_parses():
    r = LeaseReply.from_bytes(msgpack.packb({"ok": True, "holder": 3, "epoch": 7}))
    assert (r.ok, r.holder, r.epoch) == (True, 3, 7)


@pytest.mark.parametrize("bad", [-1, 2**31, True, 1.5, "3"])
def test_a_reset_request_carries_a_checked_seed(bad):
    assert LeaseRequest.from_bytes(LeaseRequest("reset", 1, seed=12).to_bytes()).seed == 12
    m = msgpack.unpackb(LeaseRequest("reset", 1).to_bytes())
    m["seed"] = bad
    with pytest.raises(ValueError, match="seed must be"):
        LeaseRequest.from_bytes(msgpack.packb(m))
