"""Shared helpers: the G1 profile, free ports, and packets from a known sender."""

from __future__ import annotations

import socket

import pytest

from homie_common.profiles import RobotProfile, load_profile


@pytest.fixture(scope="session")
def g1() -> RobotProfile:
    return load_profile("g1")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def port() -> int:
    return free_port()


# The link emulator's fixtures (`make_link`, `link_emulator`) for every test folder.
from tests.linkemu.fixtures import link_emulator, make_link  # noqa: E402,F401
