"""Command lines built from config dataclasses: the default, its unit and its scale come from the field."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field

import pytest

from homie_cli.commands import Subcommand, dispatch, epilog
from homie_cli.options import add_options, from_args, opt


@dataclass
class Example:
    watchdog_s: float = field(default=0.1, metadata=opt("hold after this long", flag="--watchdog-ms", unit="ms",
                                                        scale=1000.0))
    rate_hz: float = field(default=250.0, metadata=opt("packets per second", flag="--rate", unit="Hz"))
    auto: bool = field(default=False, metadata=opt("send as a policy"))
    episodes: int | None = field(default=None, metadata=opt("stop after N", metavar="N"))
    hidden: int = 3  # no metadata: not an option


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="x")
    add_options(p, Example)
    return p


def test_help_states_the_dataclass_default_in_the_flags_unit():
    text = parser().format_help()
    assert "--watchdog-ms ms" in text and "(default 100 ms)" in text
    assert "(default 250 Hz)" in text and "(default off)" in text and "(default none)" in text
    assert "--hidden" not in text


def test_omitted_options_keep_the_dataclass_default_and_given_ones_are_scaled_back():
    assert from_args(Example, parser().parse_args([])) == Example()
    cfg = from_args(Example, parser().parse_args(["--watchdog-ms", "150", "--auto", "--episodes", "2"]), hidden=9)
    assert cfg == Example(watchdog_s=0.15, auto=True, episodes=2, hidden=9)


def test_a_bad_value_is_argparses_one_line_error(capsys):
    with pytest.raises(SystemExit):
        parser().parse_args(["--rate", "fast"])
    assert "invalid float value: 'fast'" in capsys.readouterr().err


def test_every_subcommand_is_listed_and_dispatched():
    called = []
    subs = {"one": Subcommand("the first", "json:dumps")}
    assert "one  the first" in epilog(subs, "prog")
    assert dispatch(["two", "--x"], subs, lambda argv: called.append(argv) or 7) == 7 and called == [["two", "--x"]]
    assert dispatch(["one"], subs, lambda argv: 0) == "[]"  # json.dumps([]): the subcommand got the rest of argv
