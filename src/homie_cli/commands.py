"""One subcommand tree per program: `prog SUBCOMMAND ...` dispatches, `prog --help` lists them all.

Each program keeps its main job on the bare command (`homie-robot --sim`) and names its
other jobs as subcommands, each a `module:function` taking its own argv so it loads only
when used (a cockpit never imports the simulator to print its help).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Subcommand:
    summary: str
    target: str  # "package.module:function", called with the argv after the subcommand's name

    def run(self, argv: list[str]) -> int:
        module, _, func = self.target.partition(":")
        return getattr(importlib.import_module(module), func)(argv)


def epilog(subcommands: dict[str, Subcommand], prog: str) -> str:
    width = max(map(len, subcommands))
    lines = [f"  {name:<{width}}  {sub.summary}" for name, sub in subcommands.items()]
    return "subcommands (`" + prog + " SUBCOMMAND --help` for each):\n" + "\n".join(lines)


def program_parser(prog: str, description: str, subcommands: dict[str, Subcommand]) -> argparse.ArgumentParser:
    """The bare command's parser, its help ending with the list of subcommands."""
    return argparse.ArgumentParser(prog=prog, description=description, epilog=epilog(subcommands, prog),
                                   formatter_class=argparse.RawDescriptionHelpFormatter)


def dispatch(argv: list[str], subcommands: dict[str, Subcommand], run: Callable[[list[str]], int]) -> int:
    """A subcommand's function if argv starts with one, else the program's own `run`."""
    if argv and argv[0] in subcommands:
        return subcommands[argv[0]].run(argv[1:])
    return run(argv)


def exit_now(rc: int) -> None:
    """End a console program that has finished its work, skipping the interpreter's teardown.

    Everything is closed and flushed when a program's `main` returns; what is left is the
    final garbage collection of torch, MuJoCo and Zenoh objects, which took 10-16 s under
    load after a SIGTERM. A program must be gone within 2 s of one, so this exits at once.
    """
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(rc)


def console(main: Callable[[list[str] | None], int]) -> Callable[[], None]:
    """The console-script entry point for `main`: run it, then `exit_now` with its code."""
    def entry() -> None:
        try:
            rc = main(None)
        except SystemExit as exc:  # argparse's --help and usage errors
            rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            if not isinstance(exc.code, int) and exc.code is not None:
                print(exc.code, file=sys.stderr)
        exit_now(int(rc or 0))
    return entry
