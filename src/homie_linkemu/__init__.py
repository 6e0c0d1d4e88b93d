"""homie_linkemu: an emulated Wi-Fi link between a cockpit and a robot namespace.

The kernel here has no sch_netem, so the link is two network namespaces
(`hm_cockpit` 10.77.0.1, `hm_robot` 10.77.0.2) joined by TUN devices and a Python
relay that applies, per direction: delay + uniform jitter released in order, random
loss, a rate cap (token bucket in the relay with a bounded, tail-dropping queue), and
a cut switch. Programs run inside with `ip netns exec` (`LinkEmulator.run_in`).

Zenoh: sessions on one host use shared memory for payloads >= 3 KB, which bypasses
the emulated link. Every session under test must disable it: the JSON5
`NO_SHM_JSON5`, `zenoh_json5()` for a whole --zenoh-config file, or
`cfg.insert_json5(SHM_KEY, SHM_OFF_VALUE)`.
"""

from .emulator import Direction, LinkEmulator, LinkNames, LinkStats, unavailable_reason
from .lane import DirectionStats
from .profiles import PRESETS, LinkProfile, get_profile
from .zenoh_config import NO_SHM_JSON5, SHM_KEY, SHM_OFF_VALUE, zenoh_json5

__all__ = [
    "Direction",
    "DirectionStats",
    "LinkEmulator",
    "LinkNames",
    "LinkProfile",
    "LinkStats",
    "NO_SHM_JSON5",
    "PRESETS",
    "SHM_KEY",
    "SHM_OFF_VALUE",
    "get_profile",
    "unavailable_reason",
    "zenoh_json5",
]
