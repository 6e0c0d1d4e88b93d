"""Emulators in child processes: they die with their parent and stop when asked, or are killed.

An emulated bus or board runs in its own process so it never waits on the host's GIL, as
a real device does not share an interpreter with its host.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import signal


def die_with_parent() -> None:
    """Linux: SIGTERM this process when its parent dies, so a killed host leaves no emulator behind."""
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM, 0, 0, 0)  # PR_SET_PDEATHSIG


def stop_child(proc: multiprocessing.process.BaseProcess | None, grace_s: float = 5.0) -> None:
    """SIGTERM, then SIGKILL if it is still there after `grace_s`."""
    if proc is None:
        return
    proc.terminate()
    proc.join(timeout=grace_s)
    if proc.is_alive():
        proc.kill()
        proc.join()
