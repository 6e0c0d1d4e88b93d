"""Repeat one benchmark run beside CPU-bound processes, and report how many of them succeeded."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

from bench.machine import describe, machine_info


def busy_loops(n: int) -> list[subprocess.Popen]:
    """`n` processes that do nothing but keep a core busy."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True) for _ in range(n)]


def repeat_beside_load(repeat: int, load: int, one: Callable[[], dict], line: Callable[[dict], str]) -> list[dict]:
    """`one()` `repeat` times beside `load` busy loops; each result has "ok" (and "tail", printed when not)."""
    loops = busy_loops(load)
    runs: list[dict] = []
    try:
        for i in range(repeat):
            r = one()
            runs.append(r)
            print(f"run {i + 1}: {line(r)}", flush=True)
            if not r["ok"]:
                print(r.get("tail", ""))
    finally:
        for q in loops:
            q.kill()
    return runs


def report(what: str, load: int, runs: list[dict], path: Path | None) -> int:
    """Print and (with `path`) write the tally; 0 when every run succeeded."""
    ok = sum(bool(r["ok"]) for r in runs)
    print(f"{what} beside {load} busy loops: {ok} of {len(runs)} succeeded on {describe(machine_info())}")
    if path is not None:
        path.write_text(json.dumps({"machine": machine_info(), "load": load, "succeeded": ok, "runs": runs}, indent=2))
    return 0 if ok == len(runs) else 1
