"""The emulator's logic without root: lanes under a fake clock, profiles, CLI parsing, Zenoh snippet."""

from __future__ import annotations

import random

import pytest
import zenoh

from homie_linkemu import NO_SHM_JSON5, PRESETS, SHM_KEY, LinkProfile, get_profile, zenoh_json5
from homie_linkemu.cli import _overrides, build_parser
from homie_linkemu.names import LinkNames, directions
from homie_linkemu.lane import Lane
from homie_linkemu.rundir import check_prefix


def run_lane(lane: Lane, arrivals: list[tuple[float, bytes]], until: float, step: float = 1e-4) -> list[tuple[float, bytes]]:
    """Feed `arrivals` (time, packet) and poll every `step`; return (time, packet) written."""
    out: list[tuple[float, bytes]] = []
    i, t = 0, 0.0
    while t <= until:
        while i < len(arrivals) and arrivals[i][0] <= t:
            lane.offer(arrivals[i][1], t)
            i += 1
        out += [(t, p) for p in lane.pop_due(t)]
        t += step
    return out


def numbered(n: int, spacing: float, size: int = 100) -> list[tuple[float, bytes]]:
    return [(k * spacing, k.to_bytes(4, "big") + bytes(size - 4)) for k in range(n)]


def test_delay_and_jitter_release_in_order() -> None:
    lane = Lane(LinkProfile(delay_ms=5, jitter_ms=4), random.Random(1))
    sent = numbered(500, 0.0002)
    out = run_lane(lane, sent, until=0.2)
    seqs = [int.from_bytes(p[:4], "big") for _t, p in out]
    assert seqs == list(range(500))
    delays = [t - sent[s][0] for (t, _p), s in zip(out, seqs)]
    assert min(delays) >= 0.001 - 1e-9 and max(delays) <= 0.0095


def test_delay_without_jitter_is_exact() -> None:
    lane = Lane(LinkProfile(delay_ms=3), random.Random(1))
    out = run_lane(lane, [(0.01, b"x")], until=0.02)
    assert len(out) == 1 and out[0][0] == pytest.approx(0.013, abs=2e-4)


def test_loss_rate_matches_profile() -> None:
    lane = Lane(LinkProfile(loss_pct=5), random.Random(7))
    for k in range(20000):
        lane.offer(b"p", k * 1e-5)
    assert 0.04 <= lane.stats.dropped["loss"] / 20000 <= 0.06
    assert len(lane.pop_due(1.0)) == 20000 - lane.stats.dropped["loss"]


def test_token_bucket_caps_rate_and_bounds_queue() -> None:
    p = LinkProfile(rate_mbit=8)  # 1 MB/s
    lane = Lane(p, random.Random(1))
    out = run_lane(lane, numbered(10000, 1e-4, size=1000), until=1.0)  # offer 10 MB/s for 1 s
    sent_bytes = sum(len(pkt) for _t, pkt in out)
    assert 1_000_000 <= sent_bytes <= 1_000_000 + p.burst_bytes + 2000
    assert lane.stats.dropped["queue_full"] > 8000
    assert lane.in_flight * 1000 <= p.queue_bytes


def test_cut_drops_in_flight_and_new_packets_then_heals() -> None:
    lane = Lane(LinkProfile(delay_ms=10), random.Random(1))
    lane.offer(b"a", 0.0)
    assert lane.set_cut(True) == 1
    lane.offer(b"b", 0.001)
    assert lane.pop_due(1.0) == [] and lane.stats.dropped["cut"] == 2
    lane.set_cut(False)
    lane.offer(b"c", 1.0)
    assert lane.pop_due(1.02) == [b"c"]


def test_removing_cap_releases_queue() -> None:
    lane = Lane(LinkProfile(rate_mbit=0.1, burst_kb=1.5), random.Random(1))
    for _ in range(10):
        lane.offer(bytes(1000), 0.0)
    assert len(lane.pop_due(0.0)) == 1
    lane.set_profile(LinkProfile(), 0.0)
    assert len(lane.pop_due(0.0)) == lane.stats.received - 1 - lane.stats.total_dropped


def test_next_event_says_when_to_wake() -> None:
    lane = Lane(LinkProfile(delay_ms=4), random.Random(1))
    assert lane.next_event(0.0) is None
    lane.offer(b"x", 1.0)
    assert lane.next_event(1.0) == pytest.approx(1.004)


def test_presets_and_validation() -> None:
    assert get_profile("wifi-good") == LinkProfile(3, 2, 1)
    assert get_profile("wifi-bad") == LinkProfile(10, 8, 5, 8)
    assert get_profile("clean") == LinkProfile()
    assert set(PRESETS) >= {"clean", "wifi-good", "wifi-bad"}
    with pytest.raises(ValueError, match="known: clean"):
        get_profile("wifi-great")
    for bad in ({"loss_pct": 101}, {"delay_ms": -1}, {"rate_mbit": 0}, {"jitter_ms": float("nan")}):
        with pytest.raises(ValueError):
            LinkProfile(**bad)


def test_names_and_directions() -> None:
    n = LinkNames("lab", 12)
    assert (n.cockpit_ns, n.robot_ns, n.cockpit_addr, n.robot_addr) == ("lab_cockpit", "lab_robot", "10.12.0.1", "10.12.0.2")
    assert n.ns("robot") == "lab_robot" and n.addr("lab_cockpit") == "10.12.0.1"
    assert directions("c2r") == ["cockpit_to_robot"] and len(directions(None)) == 2
    for bad in ("Hm", "a" * 13, "x/y", "1a"):
        with pytest.raises(ValueError):
            check_prefix(bad)
    with pytest.raises(ValueError):
        LinkNames("hm", 256)


def test_cli_overrides() -> None:
    args = build_parser().parse_args(["profile", "wifi-bad", "--rate", "none", "--loss", "2"])
    assert _overrides(args) == {"loss_pct": 2.0, "rate_mbit": None}
    assert _overrides(build_parser().parse_args(["up"])) == {}


def test_zenoh_snippets_disable_shm() -> None:
    assert zenoh.Config.from_json5(NO_SHM_JSON5).get_json(SHM_KEY) == "false"
    cfg = zenoh.Config.from_json5(zenoh_json5(listen=["tcp/10.77.0.2:7447"]).split("\n", 1)[1])
    assert cfg.get_json(SHM_KEY) == "false"
    assert "10.77.0.2" in cfg.get_json("listen/endpoints")
