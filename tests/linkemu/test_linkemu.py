"""Real UDP traffic between the two namespaces through the emulated link.

Each check fails if the feature it names is missing: no delay, no loss, no ordering, no
cap, no cut. Timing bounds are floors only (the emulator delays at least this much, the
jitter spreads at least this much): a slower or busier machine can only add delay, so it
cannot fail them. The figures themselves (RTTs, one-way medians, Mbit/s through a cap and
without one) are bench/bench_linkemu.py's.
"""

from __future__ import annotations

import signal
import statistics
import subprocess
import sys

import pytest

from homie_linkemu import LinkEmulator, LinkNames, LinkProfile, netns, unavailable_reason
from homie_linkemu.rundir import PrefixBusy, RunDir
from tests.linkemu import probes
from tests.linkemu.fixtures import unique_prefix
from tests import reaper
from tests.timing import scaled

needs_emulator = pytest.mark.skipif(unavailable_reason() is not None, reason=str(unavailable_reason()))


def quartiles(values: list[float]) -> tuple[float, float, float]:
    q1, q2, q3 = statistics.quantiles(values, n=4)
    return q1, q2, q3


@pytest.mark.parametrize("link_emulator", ["wifi-good"], indirect=True)
def test_wifi_good_delay_and_jitter(link_emulator: LinkEmulator) -> None:
    link = link_emulator
    probes.echo_server(link)
    rtt = probes.rtts(probes.ping(link, 200, 0.01))
    assert len(rtt) >= 180, f"{len(rtt)}/200 replies at 1 % loss per direction"
    print(f"\nwifi-good: RTT median {probes.median(rtt):.2f} ms, {len(rtt)}/200 replies")
    assert probes.median(rtt) >= 4.0, f"RTT median {probes.median(rtt):.2f} ms, want 2 x (3 ± 2) ms"

    owd = probes.one_way(link, 200, 0.01)["owd_ms"]
    q1, med, q3 = quartiles(owd)
    print(f"wifi-good: one-way median {med:.2f} ms, IQR {q3 - q1:.2f} ms")
    assert med >= 2.0, f"one-way median {med:.2f} ms, want about 3 ms"
    assert q3 - q1 >= 0.8, f"one-way IQR {q3 - q1:.2f} ms: uniform ±2 ms jitter gives about 2 ms"


def test_clean_link_adds_no_delay(link_emulator: LinkEmulator) -> None:
    probes.echo_server(link_emulator)
    rtt = probes.rtts(probes.ping(link_emulator, 100, 0.005))
    print(f"\nclean: RTT median {probes.median(rtt):.3f} ms")
    assert len(rtt) == 100 and min(rtt) > 0
    assert all(p == LinkProfile() for p in link_emulator.profiles().values())  # nothing added: no delay, loss, cap
    assert sum(link_emulator.stats().cockpit_to_robot.dropped.values()) == 0


def test_directions_are_independent_and_profile_changes_at_run_time(link_emulator: LinkEmulator) -> None:
    link = link_emulator
    link.set_profile(LinkProfile(delay_ms=20.0), direction="c2r")
    assert link.profiles()["robot_to_cockpit"] == LinkProfile()
    c2r = probes.median(probes.one_way(link, 100, 0.005, frm="cockpit", to="robot")["owd_ms"])
    r2c = probes.median(probes.one_way(link, 100, 0.005, frm="robot", to="cockpit")["owd_ms"])
    print(f"\nasymmetric: c2r median {c2r:.2f} ms (20 ms set), r2c median {r2c:.3f} ms (clean)")
    assert c2r >= 19.0, f"cockpit->robot median {c2r:.2f} ms, want 20 ms"
    assert r2c < c2r / 2, f"robot->cockpit median {r2c:.2f} ms, want none of the 20 ms"  # same machine, same load


@pytest.mark.parametrize("link_emulator", ["wifi-bad"], indirect=True)
def test_loss_near_configured_percentage(link_emulator: LinkEmulator) -> None:
    got = probes.one_way(link_emulator, 2000, 0.001)
    lost = 2000 - got["count"]
    print(f"\nwifi-bad: lost {lost}/2000 = {lost / 20:.2f} %")
    assert 0.02 <= lost / 2000 <= 0.09, f"lost {lost}/2000 = {lost / 20:.1f} %, want about 5 %"
    counted = link_emulator.stats().cockpit_to_robot.dropped.get("loss", 0)
    assert abs(counted - lost) <= 10, f"emulator counted {counted} losses, sink missed {lost}"


def test_no_reordering_under_jitter(make_link) -> None:
    # 0.25 ms apart with ±4 ms jitter: without in-order release most packets would swap.
    link = make_link(LinkProfile(delay_ms=5.0, jitter_ms=4.0))
    seqs = probes.one_way(link, 2000, 0.00025)["seqs"]
    assert len(seqs) >= 1990, f"only {len(seqs)}/2000 arrived on a lossless link"
    swaps = sum(1 for a, b in zip(seqs, seqs[1:]) if b <= a)
    assert swaps == 0, f"{swaps} packets arrived out of order"


def test_rate_cap_limits_throughput(make_link) -> None:
    size = 1200
    interval = (size + probes.UDP_IP_OVERHEAD) * 8 / 20e6  # offer 20 Mbit/s for 2 s
    count = int(2.0 / interval)
    capped = make_link(LinkProfile(rate_mbit=8.0))
    got = probes.one_way(capped, count, interval, size=size)
    rate = probes.throughput_mbit(got, size, on_wire=True)
    print(f"\n8 Mbit/s cap: {rate:.2f} Mbit/s IP ({probes.throughput_mbit(got, size):.2f} payload), 20 offered")
    # The cap's queue overflowed and dropped what did not fit, nothing else did (Mbit/s: bench/bench_linkemu.py).
    stats = capped.stats().cockpit_to_robot
    assert stats.dropped.get("queue_full", 0) > 0 and got["count"] < count, (stats, got["count"], count)

    clean = make_link("clean")
    free = probes.throughput_mbit(probes.one_way(clean, count, interval, size=size), size, on_wire=True)
    print(f"no cap: {free:.2f} Mbit/s IP, 20 offered")
    assert free > 0 and not clean.stats().cockpit_to_robot.dropped, clean.stats()


def test_cut_drops_everything_and_heal_restores(link_emulator: LinkEmulator) -> None:
    link = link_emulator
    probes.echo_server(link)
    assert len(probes.ping(link, 30, 0.01)["replies"]) == 30
    link.cut(True)
    assert all(link.cuts().values())
    cut = probes.ping(link, 50, 0.01, wait=0.3)
    assert cut["replies"] == [], f"{len(cut['replies'])} replies through a cut link"
    assert link.stats().cockpit_to_robot.dropped.get("cut", 0) >= 50
    link.cut(False)
    healed = probes.ping(link, 50, 0.01)
    assert len(healed["replies"]) == 50, f"{len(healed['replies'])}/50 replies after healing"


def test_namespaces_addresses_routes_mtu(link_emulator: LinkEmulator) -> None:
    n = link_emulator.names
    for ns, peer in ((n.cockpit_ns, n.robot_addr), (n.robot_ns, n.cockpit_addr)):
        assert "dev emu0" in netns.ip("route", "get", peer, netns=ns).stdout
        link = netns.ip("link", "show", "dev", "emu0", netns=ns).stdout
        assert "mtu 1500" in link and ",UP" in link
        assert "UP" in netns.ip("link", "show", "dev", "lo", netns=ns).stdout


@needs_emulator
def test_cleanup_after_error_and_stale_namespaces_removed() -> None:
    prefix = unique_prefix()
    stale = f"{prefix}_robot"
    netns.add(stale)  # as a crashed earlier run would have left it
    with pytest.raises(RuntimeError, match="a test failing inside the link"):
        with LinkEmulator("clean", prefix=prefix) as link:
            assert link.stale_removed == [stale]
            probes.echo_server(link)
            assert len(probes.ping(link, 5, 0.01)["replies"]) == 5
            raise RuntimeError("a test failing inside the link")
    mine = [ns for ns in netns.names() if ns.startswith(f"{prefix}_")]
    assert mine == [], f"left behind: {mine}"
    assert not RunDir.for_prefix(prefix).path.exists()


def test_prefix_in_use_is_refused_and_two_links_coexist(make_link) -> None:
    a = make_link("clean")
    with pytest.raises(PrefixBusy):
        LinkEmulator("clean", prefix=a.names.prefix).start()
    assert netns.exists(a.names.robot_ns), "the refused start must not touch the live link"
    b = make_link("clean")  # same subnet, other namespaces
    probes.echo_server(a)
    probes.echo_server(b)
    b.cut(True)
    assert len(probes.ping(a, 10, 0.01)["replies"]) == 10
    assert probes.ping(b, 10, 0.01, wait=0.2)["replies"] == []


def _cli(*args: str, timeout: float = 15) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "homie_linkemu", *args], capture_output=True, text=True,
                          timeout=scaled(timeout))


@needs_emulator
def test_cli_up_control_and_signal_cleanup() -> None:
    prefix = unique_prefix()
    up = reaper.spawn([sys.executable, "-m", "homie_linkemu", "up", "--profile", "clean", "--prefix", prefix,
                       "--subnet", "78"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    link = probes.Attached(LinkNames(prefix, 78))
    try:
        banner = []
        for line in up.stdout:  # type: ignore[union-attr]
            banner.append(line)
            if line.strip() == "ready":
                break
        text = "".join(banner)
        assert f"ip netns exec {prefix}_robot homie-robot --sim --listen tcp/10.78.0.2:7447" in text, text
        probes.echo_server(link)
        assert _cli("cut", "on", "--prefix", prefix).returncode == 0
        assert probes.ping(link, 10, 0.01, wait=0.2)["replies"] == []
        assert _cli("cut", "off", "--prefix", prefix).returncode == 0
        assert len(probes.ping(link, 10, 0.01)["replies"]) == 10
        done = _cli("profile", "wifi-bad", "--loss", "0", "--prefix", prefix)
        assert done.returncode == 0 and "10 ± 8 ms, 0 % loss, 8 Mbit/s cap" in done.stdout, done.stdout + done.stderr
        status = _cli("status", "--prefix", prefix)
        assert "dropped: cut 10" in status.stdout, status.stdout
        assert _cli("cut", "sideways", "--prefix", prefix).returncode == 2
        link.close()
        up.send_signal(signal.SIGTERM)
        assert up.wait(timeout=scaled(10)) == 0
        assert not netns.exists(f"{prefix}_robot") and not netns.exists(f"{prefix}_cockpit")
        assert not RunDir.for_prefix(prefix).path.exists()
    finally:
        link.close()
        link_cleanup(up, prefix)


@needs_emulator
def test_cli_down_after_crash() -> None:
    prefix = unique_prefix()
    up = reaper.spawn([sys.executable, "-m", "homie_linkemu", "up", "--prefix", prefix],
                      stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        while up.stdout.readline().strip() != "ready":  # type: ignore[union-attr]
            assert up.poll() is None
        up.kill()  # no cleanup runs: namespaces stay, the TUNs vanish with the fds
        up.wait()
        assert netns.exists(f"{prefix}_robot")
        done = _cli("down", "--prefix", prefix)
        assert done.returncode == 0 and f"removed {prefix}_cockpit, {prefix}_robot" in done.stdout, done.stdout
        assert not netns.exists(f"{prefix}_robot") and not RunDir.for_prefix(prefix).path.exists()
    finally:
        link_cleanup(up, prefix)


def link_cleanup(up: subprocess.Popen[str], prefix: str) -> None:
    if up.poll() is None:
        up.kill()
        up.wait()
    _cli("down", "--prefix", prefix)
    assert not any(ns.startswith(f"{prefix}_") for ns in netns.names())
