"""The house's rules, checked on the source: who may import whom.

Services (robot, cockpit, video, policy, probe) meet only on the wire, so none imports
another; the shared wire library imports no other homie package; the simulation and
driving libraries import only the wire library (and drive nothing of the services). Tools
may stand on a service's library code (training builds on the robot's π_loco runtime)
but no service imports a tool. The walk reads every `import` statement with `ast`, lazy
ones inside functions included.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

WIRE = {"homie_common"}
LIBRARIES = {"homie_cli", "homie_sim", "homie_drive"}
SERVICES = {"homie_robot", "homie_cockpit", "homie_video", "homie_policy", "homie_probe"}
TOOLS = {"homie_train_loco", "homie_linkemu", "homie_certs", "homie_router"}

# What each kind may import, besides itself.
ALLOWED = {
    "wire": WIRE,
    "library": WIRE | LIBRARIES,
    "service": WIRE | LIBRARIES,
    "tool": WIRE | LIBRARIES | SERVICES | TOOLS,
}


def kind(package: str) -> str:
    for name, members in (("wire", WIRE), ("library", LIBRARIES), ("service", SERVICES), ("tool", TOOLS)):
        if package in members:
            return name
    raise KeyError(package)


def homie_imports(path: Path) -> set[str]:
    """Top-level homie packages that a module imports (absolute imports; relative ones stay inside)."""
    tree = ast.parse(path.read_text(), str(path))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        out.update(n.split(".")[0] for n in names if n.startswith("homie_"))
    return out


def edges() -> list[tuple[str, str, Path]]:
    found = []
    for path in sorted(SRC.rglob("*.py")):
        pkg = path.relative_to(SRC).parts[0]
        for target in homie_imports(path):
            if target != pkg:
                found.append((pkg, target, path))
    return found


def test_every_package_under_src_has_a_kind():
    packages = {p.name for p in SRC.iterdir() if (p / "__init__.py").is_file()}
    assert packages == WIRE | LIBRARIES | SERVICES | TOOLS


def test_imports_follow_the_layers():
    bad = [f"{path.relative_to(SRC)}: {src} ({kind(src)}) imports {dst} ({kind(dst)})"
           for src, dst, path in edges() if dst not in ALLOWED[kind(src)]]
    assert not bad, "\n".join(bad)


def test_libraries_do_not_import_each_other_in_a_circle():
    lib_edges = {(s, d) for s, d, _ in edges() if s in LIBRARIES and d in LIBRARIES}
    assert not {(d, s) for s, d in lib_edges} & lib_edges


def test_the_checker_sees_a_forbidden_edge(tmp_path):
    """The walk itself: a lazy service-to-service import inside a function is found."""
    mod = tmp_path / "m.py"
    mod.write_text("def f():\n    from homie_cockpit.inputs import make_input\n    import homie_video.cli\n")
    assert homie_imports(mod) == {"homie_cockpit", "homie_video"}
    with pytest.raises(KeyError):
        kind("homie_nowhere")
