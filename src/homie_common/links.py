"""Which links a session really has, and a session that opens all the links it was told to.

A deploy config can ask for two links to the robot, commands on UDP and the rest on TCP
(`deploy/zenoh/`). Zenoh opens them concurrently; on a lossy, saturated link the UDP
handshake is sometimes lost, the transport comes up on TCP alone, and Zenoh never adds
the missing link afterwards (multilink reconnects one link only: zenoh#2130). Commands
then silently ride TCP behind video and retransmissions. `open_session_with_links`
checks, before anything depends on the session, and reopens it when a link is missing.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass

import zenoh

from homie_common.session import ZenohOptions, build_config, close_in_background, open_session

log = logging.getLogger("homie.links")


def link_info(link: zenoh.Link) -> dict:
    """One link as plain data: peer, destination, priorities, reliability."""
    prios = link.priorities
    return {
        "zid": str(link.zid),
        "dst": str(link.dst),
        "priorities": list(prios) if prios is not None else None,
        "reliable": link.reliability is None or link.reliability == zenoh.Reliability.RELIABLE,
        "streamed": bool(link.is_streamed),
    }


def describe_links(session: zenoh.Session) -> list[dict]:
    """The session's links: a config that meant commands for UDP is only proven by this list."""
    return [link_info(link) for link in session.info.links()]


def _describe(info: dict) -> str:
    kind = "reliable" if info["reliable"] else "best effort"
    return f"{info['dst']} to {info['zid'][:8]}, priorities {info['priorities']}, {kind}"


def log_link_events(session: zenoh.Session, logger: logging.Logger) -> zenoh.LinkEventsListener:
    """Log the links open now and every one that opens or closes later: a command link
    that falls back from UDP to TCP changes the latency tail, and the log says when."""

    def on_event(event: zenoh.LinkEvent) -> None:
        opened = str(event.kind).upper().endswith("PUT")
        logger.info("link %s: %s", "up" if opened else "down", _describe(link_info(event.link)))

    listener = session.info.declare_link_events_listener(on_event)
    for info in describe_links(session):
        logger.info("link open: %s", _describe(info))
    return listener


def endpoint_key(endpoint: str) -> tuple[str, str, str]:
    """(protocol, port, metadata): what identifies a configured endpoint among the links.

    The host is left out because the config may name it (`robot.local`) while the link
    shows the address it resolved to.
    """
    locator, _, metadata = endpoint.partition("?")
    locator = locator.split("#", 1)[0]
    proto, _, address = locator.partition("/")
    return proto, address.rsplit(":", 1)[-1], metadata


def configured_endpoints(cfg: zenoh.Config) -> list[str]:
    """The connect endpoints of a config (a list, or a per-mode table as Zenoh allows)."""
    raw = json.loads(cfg.get_json("connect/endpoints") or "[]")
    if isinstance(raw, dict):
        mode = json.loads(cfg.get_json("mode") or '"peer"') or "peer"
        raw = raw.get(mode, [])
    return [str(e) for e in raw or []]


def missing_endpoints(session: zenoh.Session, endpoints: list[str]) -> list[str]:
    """The configured endpoints that no link of the session matches."""
    have = {endpoint_key(str(link.dst)) for link in session.info.links()}
    return [e for e in endpoints if endpoint_key(e) not in have]


@dataclass(frozen=True)
class LinkCheck:
    """How long to wait for the configured links, and how often to reopen for them."""

    wait_s: float = 2.0
    attempts: int = 5
    poll_s: float = 0.05


def _wait_for_links(session: zenoh.Session, endpoints: list[str], check: LinkCheck) -> list[str]:
    deadline = time.monotonic() + check.wait_s
    missing = missing_endpoints(session, endpoints)
    while missing and time.monotonic() < deadline:
        time.sleep(check.poll_s)
        missing = missing_endpoints(session, endpoints)
    return missing


def open_session_with_links(opts: ZenohOptions, check: LinkCheck = LinkCheck()) -> zenoh.Session:
    """Open a session and make sure each configured connect endpoint got its link.

    All present: done. None present: the peer is not up yet; Zenoh keeps retrying and
    opens them together later, so the session is returned as is. Some but not all:
    a new session is opened (the old one closes in the background), up to `check.attempts` times, then returned
    with a warning naming what is missing.
    """
    endpoints = configured_endpoints(build_config(opts))
    session = open_session(opts)
    if len(endpoints) < 2:
        return session
    for attempt in range(1, check.attempts + 1):
        missing = _wait_for_links(session, endpoints, check)
        if not missing or len(missing) == len(endpoints):
            return session
        if attempt == check.attempts:
            break
        log.warning("no link for %s (Zenoh does not add it later); reopening the session (attempt %d of %d)",
                    ", ".join(missing), attempt + 1, check.attempts)
        stale, session = session, open_session(opts)
        close_in_background(stale)
    log.warning("after %d attempts still no link for %s: its traffic rides the other links",
                check.attempts, ", ".join(missing))
    return session
