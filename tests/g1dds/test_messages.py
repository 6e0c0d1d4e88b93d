"""homie's numpy layouts of the G1's messages against Unitree's SDK: same bytes, same CRC."""

from __future__ import annotations

import dataclasses
import random

import numpy as np
import pytest

from homie_robot.g1dds import messages as m
from tests.g1dds import NEEDS_SDK

pytest.importorskip("unitree_sdk2py", reason=NEEDS_SDK)
from unitree_sdk2py.idl import default as sdk_default  # noqa: E402
from unitree_sdk2py.utils.crc import CRC  # noqa: E402

MESSAGES = [
    ("LowCmd_", sdk_default.unitree_hg_msg_dds__LowCmd_, m.LOW_CMD),
    ("LowState_", sdk_default.unitree_hg_msg_dds__LowState_, m.LOW_STATE),
    ("HandCmd_", sdk_default.unitree_hg_msg_dds__HandCmd_, m.HAND_CMD),
    ("HandState_", sdk_default.unitree_hg_msg_dds__HandState_, m.HAND_STATE),
]


def randomize(obj, rng: random.Random) -> None:
    """Every number of an SDK message drawn at random (floats exact in float32)."""
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            randomize(v, rng)
        elif isinstance(v, list) and v and dataclasses.is_dataclass(v[0]):
            for x in v:
                randomize(x, rng)
        elif isinstance(v, list):
            setattr(obj, f.name, [rng.randint(0, 120) if isinstance(x, int) else float(np.float32(rng.uniform(-9, 9)))
                                  for x in v])
        elif isinstance(v, float):
            setattr(obj, f.name, float(np.float32(rng.uniform(-9, 9))))
        else:
            setattr(obj, f.name, rng.randint(0, 120))


@pytest.mark.parametrize("name,make,layout", MESSAGES, ids=[x[0] for x in MESSAGES])
def test_layout_reads_and_writes_the_sdks_bytes(name, make, layout):
    rng = random.Random(name)
    for _ in range(5):
        sdk_msg = make()
        randomize(sdk_msg, rng)
        wire = sdk_msg.serialize()
        ours = layout.parse(wire)
        assert ours.tobytes() == wire[:layout.size] and len(wire) == layout.size
        rebuilt = layout.new()
        for path in layout.fields:
            if not path.endswith("#len"):
                rebuilt.set(path, ours.get(path))
        assert rebuilt.tobytes() == wire  # every field found where the SDK put it
    motors = "motor_cmd" if "Cmd" in name else "motor_state"
    np.testing.assert_array_equal(ours.get(motors + ".q"),
                                  np.float32([getattr(sdk_msg, motors)[i].q for i in range(len(getattr(sdk_msg, motors)))]))


@pytest.mark.parametrize("make,layout", [MESSAGES[0][1:], MESSAGES[1][1:]], ids=["LowCmd_", "LowState_"])
def test_crc_is_the_sdks(make, layout):
    rng, crc = random.Random(7), CRC()
    for _ in range(20):
        sdk_msg = make()
        randomize(sdk_msg, rng)
        ours = layout.parse(sdk_msg.serialize())
        assert m.crc(ours) == crc.Crc(sdk_msg)
        sdk_msg.crc = crc.Crc(sdk_msg)
        assert m.crc_ok(layout.parse(sdk_msg.serialize()))
        sdk_msg.crc ^= 1
        assert not m.crc_ok(layout.parse(sdk_msg.serialize()))


def test_other_encodings_decode_through_the_sdk():
    from unitree_sdk2py.idl.unitree_hg.msg.dds_ import LowCmd_

    sdk_msg = sdk_default.unitree_hg_msg_dds__LowCmd_()
    randomize(sdk_msg, random.Random(3))
    xcdr2 = sdk_msg.serialize(use_version_2=True)
    assert xcdr2[:4] != sdk_msg.serialize()[:4]
    with pytest.raises(ValueError, match="not a 1004-byte XCDR1"):
        m.LOW_CMD.parse(xcdr2)
    assert m.decode(m.LOW_CMD, xcdr2, LowCmd_).tobytes() == sdk_msg.serialize()
    assert m.decode(m.LOW_CMD, b"\x00\x01\x00\x00garbage", LowCmd_) is None


def test_sequences_hold_seven():
    h = m.HAND_CMD.new()
    assert h.get("motor_cmd#len")[0] == m.HAND_MOTORS
    s = m.HAND_STATE.new()
    assert s.get("motor_state#len")[0] == m.HAND_MOTORS and s.get("press_sensor_state#len")[0] == m.HAND_SENSORS
