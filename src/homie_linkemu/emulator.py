"""LinkEmulator: two namespaces, two TUNs, one relay, torn down whatever happens.

    with LinkEmulator("wifi-good") as link:
        robot = link.run_in("robot", ["homie-robot", "--sim", "--listen", "tcp/10.77.0.2:7447",
                                      "--zenoh-config", "no-shm.json5"])  # see zenoh_config
        link.cut(True); ...; link.cut(False)
        print(link.stats())

Names come from a prefix (`hm` -> `hm_cockpit`, `hm_robot`, see names.py), so several
emulators can run side by side; each owns its prefix through a lock (rundir.py).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from . import netns, tun
from .lane import DirectionStats
from .names import Direction, LinkNames, directions
from .profiles import LinkProfile, get_profile
from .relay import Leg, Relay
from .rundir import PrefixLock, RunDir

TUN_NAME = "emu0"
MTU = 1500


@dataclass(frozen=True)
class LinkStats:
    """Per-direction counters at one instant."""

    cockpit_to_robot: DirectionStats
    robot_to_cockpit: DirectionStats
    relay_alive: bool

    def as_dict(self) -> dict[str, Any]:
        return {
            "cockpit_to_robot": self.cockpit_to_robot.as_dict(),
            "robot_to_cockpit": self.robot_to_cockpit.as_dict(),
            "relay_alive": self.relay_alive,
        }


def unavailable_reason() -> str | None:
    """Why the emulator cannot run here, or None when it can."""
    if os.geteuid() != 0:
        return "link emulator needs root (network namespaces and TUN devices)"
    if not os.path.exists("/dev/net/tun"):
        return "link emulator needs /dev/net/tun (TUN driver missing)"
    if shutil.which("ip") is None:
        return "link emulator needs iproute2 `ip`"
    return None


def remove_leftovers(names: LinkNames) -> list[str]:
    """Delete this prefix's namespaces; only call while holding (or after taking) its lock."""
    return [ns for ns in (names.cockpit_ns, names.robot_ns) if netns.delete(ns)]


class LinkEmulator:
    """Context manager; see the module docstring. Not reusable after exit."""

    def __init__(
        self,
        profile: str | LinkProfile = "wifi-good",
        *,
        prefix: str = "hm",
        subnet: int = 77,
        seed: int | None = None,
    ) -> None:
        self.names = LinkNames(prefix, subnet)
        self._initial = get_profile(profile)
        self._seed = seed
        self._lock = PrefixLock(prefix)
        self._tuns: list[tun.TunDevice] = []
        self._relay: Relay | None = None
        self._children: list[subprocess.Popen[Any]] = []
        self._created: list[str] = []
        self.stale_removed: list[str] = []

    @property
    def rundir(self) -> RunDir:
        return self._lock.rundir

    # -- life cycle -----------------------------------------------------------------

    def __enter__(self) -> "LinkEmulator":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        reason = unavailable_reason()
        if reason:
            raise RuntimeError(reason)
        self._lock.acquire()
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    def _build(self) -> None:
        n = self.names
        self.stale_removed = remove_leftovers(n)
        ends = ((n.cockpit_ns, n.cockpit_addr), (n.robot_ns, n.robot_addr))
        for ns, _addr in ends:
            netns.add(ns)
            self._created.append(ns)
            netns.ip("link", "set", "dev", "lo", "up", netns=ns)
        for ns, addr in ends:
            dev = tun.create(TUN_NAME, ns)
            self._tuns.append(dev)
            tun.configure(dev, f"{addr}/24", mtu=MTU)
        c, r = self._tuns
        legs = [Leg(Direction.C2R.value, c.fd, r.fd), Leg(Direction.R2C.value, r.fd, c.fd)]
        self._relay = Relay(legs, self._initial, seed=self._seed)
        self._relay.start()

    def close(self) -> None:
        """Stop children, relay, TUNs, namespaces, lock: each step runs even if one fails."""
        errors: list[BaseException] = []
        for step in (self._stop_children, self._stop_relay, self._delete_namespaces):
            try:
                step()
            except BaseException as exc:  # keep cleaning; report the first failure
                errors.append(exc)
        self._lock.release(remove=True)
        if errors:
            raise errors[0]

    def _stop_children(self) -> None:
        for p in self._children:
            if p.poll() is None:
                p.terminate()
        for p in self._children:
            try:
                p.wait(timeout=2)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self._children.clear()

    def _stop_relay(self) -> None:
        if self._relay is not None:
            self._relay.stop()
            self._relay = None
        for dev in self._tuns:
            dev.close()
        self._tuns.clear()

    def _delete_namespaces(self) -> None:
        for ns in self._created:
            netns.delete(ns)
        self._created.clear()

    # -- run-time control -----------------------------------------------------------

    def _need_relay(self) -> Relay:
        if self._relay is None:
            raise RuntimeError("link emulator is not running")
        return self._relay

    def cut(self, on: bool = True, direction: str | Direction | None = None) -> None:
        """Blackhole (on) or heal (off) one or both directions."""
        self._need_relay().set_cut(on, directions(direction))

    def set_profile(self, profile: str | LinkProfile, direction: str | Direction | None = None) -> None:
        self._need_relay().set_profile(get_profile(profile), directions(direction))

    def profiles(self) -> dict[str, LinkProfile]:
        return self._need_relay().profiles()

    def cuts(self) -> dict[str, bool]:
        return self._need_relay().cuts()

    def stats(self) -> LinkStats:
        relay = self._need_relay()
        s = relay.stats()
        return LinkStats(s[Direction.C2R.value], s[Direction.R2C.value], relay.alive)

    # -- programs inside ------------------------------------------------------------

    def exec_argv(self, ns: str, argv: Sequence[str]) -> list[str]:
        return netns.exec_argv(self.names.ns(ns), argv)

    def run_in(self, ns: str, argv: Sequence[str], **popen_kw: Any) -> subprocess.Popen[Any]:
        """Popen `argv` inside 'cockpit'/'robot'; terminated at exit if still running."""
        self._need_relay()
        proc = subprocess.Popen(self.exec_argv(ns, argv), **popen_kw)
        self._children.append(proc)
        return proc
