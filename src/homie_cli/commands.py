"""One subcommand tree per program: `prog SUBCOMMAND ...` dispatches, `prog --help` lists them all.

Each program keeps its main job on the bare command (`homie-robot --sim`) and names its
other jobs as subcommands, each a `module:function` taking its own argv so it loads only
when used (a cockpit never imports the simulator to print its help).
"""

from __future__ import annotations

import argparse
import importlib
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
