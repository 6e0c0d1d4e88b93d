"""Fixtures of the end-to-end tests."""

from __future__ import annotations

import pytest

from tests.e2e.procs import watched_robot


@pytest.fixture
def still_robot(tmp_path, port):
    """A `homie-robot --sim --policy none` (in the harness) and a recorder of its states, ready."""
    with watched_robot(port, tmp_path / "robot.log", "--policy", "none") as running:
        yield running
