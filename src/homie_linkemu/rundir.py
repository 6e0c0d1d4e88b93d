"""Per-prefix run directory and the lock that says which process owns a prefix.

/run/homie-linkemu/PREFIX/ holds `lock` (flock'd by the live owner, with its pid),
`control.sock` (CLI control) and `zenoh.json5`. An flock dies with its process, so a
prefix whose lock can be taken belongs to a crashed run and its leftovers are stale.
"""

from __future__ import annotations

import errno
import fcntl
import os
import re
from dataclasses import dataclass
from pathlib import Path

BASE_ENV = "HOMIE_LINKEMU_RUN_DIR"
DEFAULT_BASE = Path("/run/homie-linkemu")
PREFIX_RE = re.compile(r"^[a-z][a-z0-9]{0,11}$")


def base_dir() -> Path:
    return Path(os.environ.get(BASE_ENV) or DEFAULT_BASE)


def check_prefix(prefix: str) -> str:
    if not PREFIX_RE.match(prefix):
        raise ValueError(f"prefix {prefix!r}: use 1-12 lower-case letters/digits, starting with a letter")
    return prefix


@dataclass(frozen=True)
class RunDir:
    """Paths used by one prefix."""

    path: Path

    @classmethod
    def for_prefix(cls, prefix: str) -> "RunDir":
        return cls(base_dir() / check_prefix(prefix))

    @property
    def lock(self) -> Path:
        return self.path / "lock"

    @property
    def control(self) -> Path:
        return self.path / "control.sock"

    @property
    def zenoh_config(self) -> Path:
        return self.path / "zenoh.json5"


class PrefixBusy(RuntimeError):
    """Another live process owns this prefix."""

    def __init__(self, prefix: str, pid: int | None) -> None:
        who = f"pid {pid}" if pid and pid > 0 else "another process"
        super().__init__(
            f"link emulator prefix {prefix!r} is in use by {who}; "
            f"pick another prefix or stop it (homie-linkemu down --prefix {prefix})"
        )
        self.pid = pid


class PrefixLock:
    """flock on RunDir.lock; `release(remove=True)` deletes the files while still held."""

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self.rundir = RunDir.for_prefix(prefix)
        self._fd = -1

    def acquire(self) -> None:
        while True:
            self.rundir.path.mkdir(parents=True, exist_ok=True)
            try:
                fd = os.open(self.rundir.lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except FileNotFoundError:  # a departing owner removed the empty directory
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                    raise PrefixBusy(self.prefix, owner_pid(self.prefix)) from None
                raise
            # The previous owner may have unlinked the file between our open and flock.
            try:
                same = os.stat(self.rundir.lock).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd

    def release(self, remove: bool = True) -> None:
        if self._fd < 0:
            return
        if remove:
            for p in (self.rundir.control, self.rundir.zenoh_config, self.rundir.lock):
                p.unlink(missing_ok=True)
            remove_empty_dirs(self.rundir.path)
        os.close(self._fd)
        self._fd = -1


def remove_empty_dirs(path: Path) -> None:
    for d in (path, path.parent):
        try:
            d.rmdir()
        except OSError:
            return


def owner_pid(prefix: str) -> int | None:
    """Pid of the live owner of `prefix`, None when nobody holds the lock."""
    lock = RunDir.for_prefix(prefix).lock
    try:
        fd = os.open(lock, os.O_RDONLY | os.O_CLOEXEC)
    except FileNotFoundError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            text = os.pread(fd, 32, 0).decode(errors="replace").strip()
            return int(text) if text.isdigit() else -1
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def known_prefixes() -> list[str]:
    base = base_dir()
    if not base.is_dir():
        return []
    return sorted(p.name for p in base.iterdir() if p.is_dir() and PREFIX_RE.match(p.name))
