"""Shared helpers: the G1 profile, free ports, and packets from a known sender; the process reaper."""

from __future__ import annotations

import os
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

# Every process a test starts is stopped when it ends; waits scale with the machine (tests/reaper.py).
from tests.reaper import (  # noqa: E402,F401
    _reap_test_processes,
    pytest_collection_modifyitems,
    pytest_report_header,
    pytest_sessionfinish,
    pytest_terminal_summary,
    pytest_unconfigure,
)


@pytest.fixture(autouse=True)
def _pytest_stays_a_normal_thread():
    """A test that runs a sender or control loop in-process with real-time promotion on would
    leave pytest's thread SCHED_FIFO, and every process later tests start would inherit it
    (a loaded run showed it as two real-time tests failing far from the cause)."""
    yield
    if os.sched_getscheduler(0) != os.SCHED_OTHER:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        raise AssertionError("this test left pytest's own thread real-time: give its loop rt_priority=0")
