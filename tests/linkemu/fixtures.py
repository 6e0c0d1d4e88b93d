"""Fixtures for tests through the emulated Wi-Fi link (needs root and /dev/net/tun).

Registered for all tests by `tests/conftest.py`.

Two ways to get a running `LinkEmulator`, both torn down after the test, pass or fail:

* `link_emulator`: one link; pick the profile by indirect parametrization, default "clean":

      @pytest.mark.parametrize("link_emulator", ["wifi-good"], indirect=True)
      def test_x(link_emulator): ...

  (a `LinkProfile` works in place of a preset name).

* `make_link`: a factory for several links or keyword arguments:
  `link = make_link("wifi-bad", seed=1)`; each call gets its own prefix and namespaces.

Both skip, with the reason, where the emulator cannot run (not root, no /dev/net/tun, no `ip`).
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from homie_linkemu import LinkEmulator, LinkProfile, unavailable_reason

_counter = itertools.count()


def unique_prefix() -> str:
    """Per test process and call, so parallel runs and the default `hm` never collide."""
    return f"t{os.getpid() % 100000}x{next(_counter)}"


@pytest.fixture
def make_link() -> Iterator[Callable[..., LinkEmulator]]:
    reason = unavailable_reason()
    if reason:
        pytest.skip(f"the Wi-Fi link emulator cannot run here: {reason}")  # e.g. not root, no /dev/net/tun
    links: list[LinkEmulator] = []

    def make(profile: str | LinkProfile = "clean", **kw: Any) -> LinkEmulator:
        kw.setdefault("prefix", unique_prefix())
        link = LinkEmulator(profile, **kw)
        link.start()
        links.append(link)
        return link

    try:
        yield make
    finally:
        errors = []
        for link in links:
            try:
                link.close()
            except Exception as exc:  # close the others anyway
                errors.append(exc)
        if errors:
            raise errors[0]


@pytest.fixture
def link_emulator(request: pytest.FixtureRequest, make_link: Callable[..., LinkEmulator]) -> LinkEmulator:
    return make_link(getattr(request, "param", "clean"))
