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


class ForkedChild:
    """A forked child that sends one message (where its ptys are) once it is ready.

    Subclasses give `_target(conn)` (run in the child; the fork carries `self`, so closures
    are fine) and take the message in `_ready`.
    """

    _proc: multiprocessing.process.BaseProcess | None = None

    def _target(self, conn) -> None:
        raise NotImplementedError

    def _ready(self, message) -> None:
        pass

    def start(self, timeout: float = 10.0):
        ctx = multiprocessing.get_context("fork")
        mine, theirs = ctx.Pipe()
        self._proc = ctx.Process(target=self._target, args=(theirs,), daemon=True)
        self._proc.start()
        if not mine.poll(timeout):
            self.stop()
            raise RuntimeError("the emulator process did not start")
        self._ready(mine.recv())
        return self

    def alive(self) -> bool:
        return self._proc is not None and self._proc.is_alive()

    def stop(self) -> None:
        stop_child(self._proc)
        self._proc = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
