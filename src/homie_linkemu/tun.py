"""TUN devices: the two ends of the emulated link, one per namespace.

Each device is created from inside its namespace (netns.call_in) so it never exists in
the host namespace, and is non-persistent: if the relay dies, the kernel removes it.
IFF_NO_PI means a read gives exactly one IP packet with no extra header.
"""

from __future__ import annotations

import fcntl
import os
import struct
from dataclasses import dataclass

from . import netns

TUNSETIFF = 0x400454CA
IFF_TUN = 0x0001
IFF_NO_PI = 0x1000
IFNAMSIZ = 16


@dataclass
class TunDevice:
    """An open TUN: `fd` reads/writes IP packets of device `name` in namespace `netns`."""

    fd: int
    name: str
    netns: str

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


def _open(name: str) -> tuple[int, str]:
    if len(name.encode()) >= IFNAMSIZ:
        raise ValueError(f"interface name {name!r} is longer than {IFNAMSIZ - 1} bytes")
    fd = os.open("/dev/net/tun", os.O_RDWR | os.O_CLOEXEC | os.O_NONBLOCK)
    try:
        ifr = struct.pack("16sH", name.encode(), IFF_TUN | IFF_NO_PI)
        got = fcntl.ioctl(fd, TUNSETIFF, ifr)
    except BaseException:
        os.close(fd)
        raise
    return fd, got[:IFNAMSIZ].rstrip(b"\0").decode()


def create(name: str, ns: str) -> TunDevice:
    """Open a new TUN `name` inside namespace `ns` (non-blocking fd)."""
    fd, actual = netns.call_in(ns, lambda: _open(name))
    return TunDevice(fd=fd, name=actual, netns=ns)


def configure(dev: TunDevice, cidr: str, mtu: int = 1500) -> None:
    """Address (the /24 adds the route to the peer), MTU, no IPv6 link-local, up.

    addrgenmode none keeps the kernel from sending IPv6 router solicitations and MLD
    reports through the link, so the stats count only the traffic under test.
    """
    netns.ip("link", "set", "dev", dev.name, "mtu", str(mtu), "addrgenmode", "none", netns=dev.netns)
    netns.ip("addr", "add", cidr, "dev", dev.name, netns=dev.netns)
    netns.ip("link", "set", "dev", dev.name, "up", netns=dev.netns)
