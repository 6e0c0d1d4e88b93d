"""The cockpit's typed configuration refuses values the sender cannot honour."""

import pytest

from homie_drive.config import DriveConfig


@pytest.mark.parametrize("kwargs, message", [
    ({"rate_hz": 0}, "--rate"),
    ({"rate_hz": 5000}, "--rate"),
    ({"copies": 0}, "--copies"),
    ({"copies": 9}, "--copies"),
    ({"source_id": 70000}, "--source-id"),
])
def test_out_of_range_values_name_their_flag(kwargs, message):
    with pytest.raises(ValueError, match=message):
        DriveConfig(**kwargs)


def test_defaults_are_valid():
    cfg = DriveConfig()
    assert cfg.copies == 1 and 1 <= cfg.source_id <= 0xFFFF
