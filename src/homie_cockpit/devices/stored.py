"""Calibration files: written whole or not at all, read with an error that says what to run.

Every device keeps its calibration as one JSON document per device; these two functions
are the only way they touch the disk, so a crash mid-write never leaves half a file and a
missing file always names the command that makes it.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path


def calibration_dir() -> Path:
    """`$XDG_CONFIG_HOME/homie/calibration` (default `~/.config/homie/calibration`)."""
    base = os.environ.get("XDG_CONFIG_HOME") or os.path.join(os.path.expanduser("~"), ".config")
    return Path(base) / "homie" / "calibration"


def device_file(kind: str, serial: str, directory: str | Path | None = None) -> Path:
    """`<dir>/<kind>-<serial>.json`, the serial made safe for a file name."""
    safe = re.sub(r"[^A-Za-z0-9._+-]", "_", serial) or "unknown"
    return Path(directory or calibration_dir()) / f"{kind}-{safe}.json"


def save_json(path: Path, doc: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(doc, indent=2) + "\n")
    os.replace(tmp, path)  # never a half-written calibration
    return path


def load_json(path: str | Path, error: type[Exception], missing: str) -> dict:
    """The document at `path`; `error(...)` naming `missing` (what to run) when there is none."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise error(f"no {missing} at {path}") from None
    except (OSError, ValueError) as e:
        raise error(f"{path}: unreadable ({e})") from None
    if not isinstance(doc, dict):
        raise error(f"{path}: not a calibration (a JSON object), but {type(doc).__name__}: recalibrate")
    return doc


def check_format(doc: dict, fmt: str, version: int, what: str, error: type[Exception], source: str) -> None:
    """Refuse a document of another kind, or of a version this homie does not read."""
    if doc.get("format") != fmt:
        raise error(f"{source}: not {what} (format {doc.get('format')!r})")
    if doc.get("version") != version:
        raise error(f"{source}: calibration version {doc.get('version')}, this homie reads {version}: recalibrate")
