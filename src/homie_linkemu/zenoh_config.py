"""Zenoh settings for sessions that must really cross the emulated link.

Two Zenoh sessions on one host negotiate shared memory and then pass payloads of
3 KB and more through /dev/shm, which `ip netns exec` does not separate: large
messages (video) would silently bypass the emulator (docs/networking.md §3.6). Every
session in a test through the emulator must run with
`transport/shared_memory/enabled: false`; multicast scouting is off too, since
homie uses explicit endpoints.
"""

from __future__ import annotations

import json
from pathlib import Path

# The one key that matters, as `zenoh.Config.insert_json5(SHM_KEY, SHM_OFF_VALUE)`.
SHM_KEY = "transport/shared_memory/enabled"
SHM_OFF_VALUE = "false"

NO_SHM_JSON5 = "{ transport: { shared_memory: { enabled: false } } }"


def zenoh_json5(*, listen: list[str] | None = None, connect: list[str] | None = None) -> str:
    """A complete peer config (for --zenoh-config FILE): no SHM, no scouting, endpoints."""
    cfg: dict[str, object] = {
        "mode": "peer",
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"shared_memory": {"enabled": False}},
    }
    if listen:
        cfg["listen"] = {"endpoints": list(listen)}
    if connect:
        cfg["connect"] = {"endpoints": list(connect)}
    return "// written by homie-linkemu: SHM off so traffic crosses the emulated link\n" + json.dumps(cfg, indent=2) + "\n"


def write_zenoh_config(path: Path) -> Path:
    path.write_text(zenoh_json5())
    return path
