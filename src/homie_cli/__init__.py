"""Command lines built from the config dataclasses, so a default is stated once.

`options` turns a dataclass's fields (type, default, and `opt(...)` metadata: flag, help,
unit) into argparse options and back into the dataclass; `commands` gives each program
one subcommand tree whose `--help` lists every subcommand. No homie package is imported
here: every program, service or tool, may stand on it.
"""
