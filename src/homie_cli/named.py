"""Files a program ships, reachable by name from any folder: `--config g1`, `--input script wave`."""

from __future__ import annotations

from pathlib import Path


def shipped_names(folder: Path, suffix: str) -> list[str]:
    return sorted(p.stem for p in folder.glob(f"*{suffix}"))


def resolve_named(path: str | Path, folder: Path, suffix: str, what: str) -> Path:
    """`path` if it names a file (or any path with a folder in it); else the shipped `what` of that
    name in `folder`, with or without `suffix`. FileNotFoundError names what ships."""
    p = Path(path)
    if p.is_file() or p.parent != Path("."):
        return p
    shipped = folder / (p.name if p.suffix == suffix else f"{p.name}{suffix}")
    if shipped.is_file():
        return shipped
    names = ", ".join(shipped_names(folder, suffix))
    raise FileNotFoundError(f"no {what} file {path} and no shipped {what} of that name (shipped: {names})")
