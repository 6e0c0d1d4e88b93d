"""Every console script answers --help: argparse formats help text with %, so a help line
that says "5 % of it" once made `homie-train-auto --help` crash."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

SCRIPTS = sorted(tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]["scripts"])


@pytest.mark.parametrize("name", SCRIPTS)
def test_help_prints_usage(name):
    exe = Path(sys.executable).parent / name
    if not exe.exists():
        pytest.skip(f"{name} is not installed beside {sys.executable} (pip install -e .)")
    out = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-1500:]
    assert "usage" in out.stdout.lower(), out.stdout[:500]
