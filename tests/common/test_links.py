"""Which links a session has, and the reopen when a configured link is missing (real sessions)."""

from __future__ import annotations

import logging

import pytest
import zenoh

from homie_common.links import (
    LinkCheck,
    configured_endpoints,
    describe_links,
    endpoint_key,
    missing_endpoints,
    open_session_with_links,
)
from homie_common.session import ZenohOptions, open_session
from tests.conftest import free_port


@pytest.mark.parametrize(
    "endpoint, key",
    [
        ("udp/robot.local:7447?prio=1-1;rel=0", ("udp", "7447", "prio=1-1;rel=0")),
        ("tcp/10.0.0.2:7447?prio=0-7;rel=1", ("tcp", "7447", "prio=0-7;rel=1")),
        ("tcp/[::1]:9000", ("tcp", "9000", "")),
        ("tcp/10.0.0.2:7447#iface=wlan0", ("tcp", "7447", "")),
    ],
)
def test_endpoint_key_ignores_the_host(endpoint, key):
    assert endpoint_key(endpoint) == key


def test_configured_endpoints_from_a_list_and_from_a_per_mode_table():
    cfg = zenoh.Config()
    cfg.insert_json5("connect/endpoints", '["tcp/a:1", "udp/a:1?rel=0"]')
    assert configured_endpoints(cfg) == ["tcp/a:1", "udp/a:1?rel=0"]
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("connect/endpoints", '{ peer: ["tcp/b:2"], client: ["tcp/c:3"] }')
    assert configured_endpoints(cfg) == ["tcp/b:2"]


@pytest.fixture
def listener():
    port = free_port()
    with open_session(ZenohOptions(listen=[f"tcp/127.0.0.1:{port}"])) as session:
        yield port, session


def test_missing_endpoint_named_and_links_described(listener):
    port, _ = listener
    nobody = free_port()
    ok, absent = f"tcp/127.0.0.1:{port}", f"tcp/127.0.0.1:{nobody}"
    with open_session(ZenohOptions(connect=[ok, absent])) as session:
        assert missing_endpoints(session, [ok, absent]) == [absent]
        links = describe_links(session)
    assert [(link["dst"], link["priorities"], link["reliable"]) for link in links] == [(ok, [0, 7], True)]


def test_partial_links_reopen_then_warn(listener, caplog):
    port, _ = listener
    opts = ZenohOptions(connect=[f"tcp/127.0.0.1:{port}", f"tcp/127.0.0.1:{free_port()}"])
    with caplog.at_level(logging.WARNING, logger="homie.links"):
        session = open_session_with_links(opts, LinkCheck(wait_s=0.3, attempts=3))
    try:
        warnings = [r.getMessage() for r in caplog.records]
        assert sum("reopening the session" in w for w in warnings) == 2
        assert "after 3 attempts still no link" in warnings[-1]
        assert len(describe_links(session)) == 1  # the one that works is there
    finally:
        session.close()


def test_no_link_at_all_is_left_to_zenoh_retrying(caplog):
    """Nothing up yet (robot not started) is not a partial transport: no reopen, no warning."""
    opts = ZenohOptions(connect=[f"tcp/127.0.0.1:{free_port()}", f"udp/127.0.0.1:{free_port()}"])
    with caplog.at_level(logging.INFO, logger="homie.links"):
        session = open_session_with_links(opts, LinkCheck(wait_s=0.3))
    try:
        assert not caplog.records
        assert describe_links(session) == []
    finally:
        session.close()
