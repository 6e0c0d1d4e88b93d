"""The G1's unitree_hg messages as layouts, and Unitree's CRC-32 over a command.

Member names, types and order are those of the `unitree_hg::msg::dds_` IDL that the robot,
Unitree's SDKs and everything written against them use; the Dex3-1's sequences always hold
7 motors (and 7 pressure sensors). The CRC in `crc` is the STM32 one the G1 checks: CRC-32,
polynomial 0x04C11DB7, initial value all ones, no reflection and no final xor (CRC-32/MPEG-2),
fed the message's C struct as little-endian 32-bit words, most significant bit first,
leaving out the last word (the crc field itself). A reflected CRC over bit-reversed input
is the unreflected CRC bit-reversed, so zlib's CRC-32 computes it at C speed.
"""

from __future__ import annotations

import zlib

import numpy as np

from homie_robot.g1dds.layout import F, Layout, Message

G1_MOTORS = 35  # motor slots in LowCmd_ / LowState_; the 29-DoF G1 uses the first 29
HAND_MOTORS = 7
HAND_SENSORS = 7

MOTOR_CMD = (F("mode", "u8"), F("q", "f32"), F("dq", "f32"), F("tau", "f32"), F("kp", "f32"), F("kd", "f32"),
             F("reserve", "u32"))
MOTOR_STATE = (F("mode", "u8"), F("q", "f32"), F("dq", "f32"), F("ddq", "f32"), F("tau_est", "f32"),
               F("temperature", "i16", 2), F("vol", "f32"), F("sensor", "u32", 2), F("motorstate", "u32"),
               F("reserve", "u32", 4))
IMU_STATE = (F("quaternion", "f32", 4), F("gyroscope", "f32", 3), F("accelerometer", "f32", 3), F("rpy", "f32", 3),
             F("temperature", "i16"))
PRESS_SENSOR_STATE = (F("pressure", "f32", 12), F("temperature", "f32", 12), F("lost", "u32"), F("reserve", "u32"))

LOW_CMD = Layout("unitree_hg.msg.dds_.LowCmd_", (
    F("mode_pr", "u8"), F("mode_machine", "u8"), F("motor_cmd", MOTOR_CMD, G1_MOTORS), F("reserve", "u32", 4),
    F("crc", "u32")))
LOW_STATE = Layout("unitree_hg.msg.dds_.LowState_", (
    F("version", "u32", 2), F("mode_pr", "u8"), F("mode_machine", "u8"), F("tick", "u32"), F("imu_state", IMU_STATE),
    F("motor_state", MOTOR_STATE, G1_MOTORS), F("wireless_remote", "u8", 40), F("reserve", "u32", 4),
    F("crc", "u32")))
HAND_CMD = Layout("unitree_hg.msg.dds_.HandCmd_", (
    F("motor_cmd", MOTOR_CMD, HAND_MOTORS, seq=True), F("reserve", "u32", 4)))
HAND_STATE = Layout("unitree_hg.msg.dds_.HandState_", (
    F("motor_state", MOTOR_STATE, HAND_MOTORS, seq=True), F("press_sensor_state", PRESS_SENSOR_STATE, HAND_SENSORS, seq=True),
    F("imu_state", IMU_STATE), F("power_v", "f32"), F("power_a", "f32"), F("system_v", "f32"), F("device_v", "f32"),
    F("error", "u32", 2), F("reserve", "u32", 2)))

_REV8 = bytes(int(f"{b:08b}"[::-1], 2) for b in range(256))


def crc32_words(words_le: np.ndarray) -> int:
    """CRC-32/MPEG-2 over little-endian u32 words, each fed most significant bit first."""
    big = np.ascontiguousarray(words_le, "<u4").astype(">u4").tobytes()
    reflected = zlib.crc32(big.translate(_REV8)) ^ 0xFFFFFFFF
    return int(f"{reflected:032b}"[::-1], 2)


def crc(msg: Message) -> int:
    """The crc field's value for `msg` (a LowCmd_ or LowState_)."""
    words = msg.c_struct().view("<u4")
    return crc32_words(words[:-1])


def seal(msg: Message) -> Message:
    msg.set("crc", crc(msg))
    return msg


def crc_ok(msg: Message) -> bool:
    return int(msg.get("crc")[0]) == crc(msg)


def hand_motor_mode(index: int) -> int:
    """Dex3 motor mode byte: motor id in the low nibble, status 'enabled' (1) above it, no timeout."""
    return (index & 0x0F) | (0x01 << 4)


def decode(layout: Layout, data: bytes, sdk_type: type | None = None) -> Message | None:
    """A received sample as a Message, or None if it is not one of `layout`'s.

    Samples in this layout's plain-CDR little-endian form are read as they are; any other
    encoding a peer may use (XCDR2, big endian) goes once through the SDK's own
    deserializer and back to plain CDR, which is slow but exact."""
    try:
        return layout.parse(data)
    except ValueError:
        pass
    if sdk_type is None:
        return None
    try:
        return layout.parse(sdk_type.deserialize(bytes(data)).serialize(use_version_2=False))
    except Exception:  # noqa: BLE001 - whatever a malformed sample makes the SDK raise, it is dropped and counted
        return None
