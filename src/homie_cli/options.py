"""Config dataclass fields as command-line options: the dataclass is the one place a default lives.

A field opts in with `field(default=..., metadata=opt("help", unit="s"))`; `add_options`
adds `--field-name` (or the `flag` given) with the field's type and a help line that
ends with the default and its unit, taken from the dataclass, so the help can never
disagree with the code. `scale` lets a flag speak a friendlier unit than the field
(`--watchdog-ms` for `watchdog_s`: scale 1000). `from_args` builds the dataclass from
the parsed options, leaving fields that were not given at their dataclass default.
"""

from __future__ import annotations

import argparse
import dataclasses
import typing
from typing import Any

_KEY = "homie_cli"


def opt(help: str, *, flag: str | None = None, unit: str = "", scale: float = 1.0, metavar: str | None = None,
        choices: tuple | None = None) -> dict:
    """Field metadata that makes a dataclass field a command-line option."""
    return {_KEY: {"help": help, "flag": flag, "unit": unit, "scale": scale, "metavar": metavar, "choices": choices}}


def _flag(f: dataclasses.Field) -> str:
    return f.metadata[_KEY]["flag"] or "--" + f.name.replace("_", "-")


def _dest(cls: type, f: dataclasses.Field) -> str:
    return f"{cls.__name__}.{f.name}"


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # a drawn default (a random id) is shown as such
        return None
    return dataclasses.MISSING


def _base_type(hint: Any) -> type:
    """int for `int`, `int | None`, `Optional[int]`."""
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    return args[0] if args else hint


def option_fields(cls: type) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(cls) if _KEY in f.metadata]


def add_options(parser: argparse.ArgumentParser | argparse._ArgumentGroup, cls: type) -> None:
    hints = typing.get_type_hints(cls)
    for f in option_fields(cls):
        meta = f.metadata[_KEY]
        kind = _base_type(hints[f.name])
        default = _default(f)
        if default is dataclasses.MISSING:
            raise TypeError(f"{cls.__name__}.{f.name}: an option needs a default")
        shown = "random" if default is None and f.default_factory is not dataclasses.MISSING else default
        if isinstance(shown, bool):
            shown = "on" if shown else "off"
        if kind is not bool and isinstance(shown, (int, float)) and not isinstance(shown, bool):
            shown = f"{shown * meta['scale']:g}"
        unit = f" {meta['unit']}" if meta["unit"] else ""
        text = f"{meta['help']} (default {'none' if shown is None else shown}{unit})".replace("%", "%%")  # argparse formats help
        kwargs: dict[str, Any] = {"dest": _dest(cls, f), "default": argparse.SUPPRESS, "help": text}
        if kind is bool:
            kwargs["action"] = argparse.BooleanOptionalAction
        else:
            kwargs["type"] = float if meta["scale"] != 1.0 else kind
            kwargs["metavar"] = meta["metavar"] or meta["unit"] or _flag(f).lstrip("-").upper().replace("-", "_")
            if meta["choices"]:
                kwargs["choices"] = meta["choices"]
        parser.add_argument(_flag(f), **kwargs)


def given(cls: type, args: argparse.Namespace) -> dict[str, Any]:
    """The fields of `cls` that were given on the command line, in the field's own unit."""
    out = {}
    for f in option_fields(cls):
        dest = _dest(cls, f)
        if hasattr(args, dest):
            value = getattr(args, dest)
            scale = f.metadata[_KEY]["scale"]
            out[f.name] = value / scale if scale != 1.0 else value
    return out


def from_args(cls: type, args: argparse.Namespace, **overrides: Any) -> Any:
    """`cls(**given options, **overrides)`; fields not given keep the dataclass default."""
    return cls(**{**given(cls, args), **overrides})
