"""The documentation holds together: every cited page exists, with the section it is cited for.

Code, configs and docs cite markdown pages (`docs/devices.md §4.2`, `[protocol.md](protocol.md)`).
A citation of a page that is not in the repository, or of a section the page does not have,
sends a reader nowhere, which is how the names of design notes that were never in the repository
lingered here after the notes themselves had gone. Resolution:

- a markdown link `[text](target)` is relative to the citing file's folder, as a renderer
  reads it, and must exist (any file: pages, images, folders);
- any other mention of a `*.md` path is relative to the repository root, or to the citing
  file's folder when it starts with `./` or `../`; a bare name (`protocol.md`) is looked up
  in the citing file's folder, then at the root;
- `§4.2` right after a page must be a numbered heading of that page, `"Video frame"` a
  heading's text, `#anchor` a heading's anchor.

Also: README.md stays short, docs/index.md lists every page, and docs/benchmarks.md is what
bench/make_docs.py makes of bench/results/.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
THIS = Path(__file__).resolve()

CODE_DIRS = ("src", "tests", "bench", "deploy", "examples")
CODE_SUFFIXES = {".py", ".toml", ".json5", ".sh", ".txt", ".js", ".html", ".css", ".cfg", ".ini", ".yml", ".yaml"}
SKIP_DIRS = {".git", "build", "dist", ".venv", "venv", "__pycache__", ".hypothesis", ".pytest_cache", ".benchmarks",
             "runs", "node_modules"}
# Names a program writes rather than cites: (citing file, name).
WRITTEN = {("bench/run_suite.py", "suite.md")}
# Generators of docs pages: their links are relative to the page they write, and are checked
# there (test_benchmarks_page_is_what_the_results_give keeps that page current).
GENERATORS = {"bench/make_docs.py"}

MD_PATH = re.compile(r"(?<![\w/.\-])((?:\.{1,2}/)*[\w][\w.\-]*(?:/[\w.\-]+)*\.md)(#[\w\-]+)?(?![\w/\-])")
AFTER_SECTIONS = re.compile(r"^(?:\s*,?\s*§\s*\d+(?:\.\d+)*)+")
AFTER_HEADING = re.compile(r'^,?\s*"([^"\n]{2,80})"')
MD_LINK = re.compile(r"\]\(([^)\s]+)\)")
HEADING = re.compile(r"^#{1,6}\s+(.+?)\s*#*\s*$", re.M)
HEADING_NUMBER = re.compile(r"^(\d+(?:\.\d+)*)\.?\s")
DOC_PATH = re.compile(r"`((?:src|tests|bench|deploy|examples|docs|artifacts)/[^`\s]*)`")


@dataclass
class Citation:
    source: Path  # the citing file
    line: int
    text: str  # as written
    candidates: list[Path]  # where it may resolve; the first that exists wins
    sections: list[str] = field(default_factory=list)
    heading: str | None = None
    anchor: str | None = None
    origin: str = "code"  # "code" or "docs"

    def where(self, root: Path) -> str:
        return f"{self.source.relative_to(root)}:{self.line}: {self.text}"


def repo_files(root: Path) -> list[Path]:
    """The repository's files: git's view (tracked, plus untracked not ignored), else a walk."""
    if (root / ".git").exists():
        try:
            out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"], cwd=root,
                                 capture_output=True, check=True, timeout=60).stdout
            return sorted({root / p for p in out.decode().split("\0") if p and (root / p).is_file()})
        except (OSError, subprocess.SubprocessError):
            pass
    return sorted(p for p in root.rglob("*") if p.is_file() and not any(
        part in SKIP_DIRS or part.endswith(".egg-info") for part in p.relative_to(root).parts[:-1]))


def scanned(root: Path) -> tuple[list[Path], list[Path]]:
    """(code files, markdown files) that are checked."""
    code, docs = [], []
    for p in repo_files(root):
        rel = p.relative_to(root)
        if p.resolve() == THIS or rel.as_posix() in GENERATORS:
            continue  # this file's missing pages are made up on purpose; generators: see GENERATORS
        if p.suffix == ".md":
            docs.append(p)
        elif p.suffix in CODE_SUFFIXES and (rel.parts[0] in CODE_DIRS or len(rel.parts) == 1):
            code.append(p)
    return code, docs


def _candidates(root: Path, source: Path, path: str) -> list[Path]:
    if path.startswith(("./", "../")):
        return [source.parent / path]
    if "/" not in path:
        return [source.parent / path, root / path]
    return [root / path]


def _line_of(text: str, pos: int) -> int:
    return text.count("\n", 0, pos) + 1


def citations(root: Path) -> list[Citation]:
    code, docs = scanned(root)
    out: list[Citation] = []
    for origin, files in (("code", code), ("docs", docs)):
        for source in files:
            text = source.read_text(errors="replace")
            rel = source.relative_to(root).as_posix()
            targets: list[range] = []  # link targets, so a path is not read twice
            if origin == "docs":
                for m in MD_LINK.finditer(text):
                    target = m.group(1)
                    targets.append(range(m.start(1), m.end(1)))
                    if re.match(r"^[a-z][a-z0-9+.\-]*:", target) or target.startswith("#"):
                        continue  # a URL, or an anchor in the same page
                    path, _, anchor = target.partition("#")
                    sections, heading = _after(text, m.end())
                    out.append(Citation(source, _line_of(text, m.start()), target, [source.parent / path], sections,
                                        heading, anchor or None, origin))
            for m in MD_PATH.finditer(text):
                path = m.group(1)
                if (rel, path) in WRITTEN or any(m.start() in r for r in targets):
                    continue
                sections, heading = _after(text, m.end())
                out.append(Citation(source, _line_of(text, m.start()), m.group(0), _candidates(root, source, path),
                                    sections, heading, m.group(2)[1:] if m.group(2) else None, origin))
    return out


def _after(text: str, end: int) -> tuple[list[str], str | None]:
    """The sections (`§4.2, §4.4`) or the quoted heading that follow a citation."""
    rest = text[end:end + 120]
    sec = AFTER_SECTIONS.match(rest)
    if sec:
        return re.findall(r"\d+(?:\.\d+)*", sec.group(0)), None
    head = AFTER_HEADING.match(rest)
    return [], head.group(1) if head else None


def slug(heading: str) -> str:
    """A heading's anchor, as GitHub makes it."""
    h = heading.strip().lower().replace("`", "")
    return re.sub(r"[^\w\- ]", "", h).replace(" ", "-")


def headings(page: Path) -> list[str]:
    return [h.replace("`", "") for h in HEADING.findall(page.read_text(errors="replace"))]


def problems(root: Path, cites: list[Citation] | None = None) -> list[str]:
    bad = []
    for c in citations(root) if cites is None else cites:
        found = next((p for p in c.candidates if p.exists()), None)
        if found is None:
            tried = ", ".join(str(p.relative_to(root)) if p.is_relative_to(root) else str(p) for p in c.candidates)
            bad.append(f"{c.where(root)}: no such file ({tried})")
            continue
        if not (c.sections or c.heading or c.anchor):
            continue
        if found.suffix != ".md" or not found.is_file():
            bad.append(f"{c.where(root)}: a section of something that is not a page")
            continue
        hs = headings(found)
        numbers = {m.group(1) for h in hs if (m := HEADING_NUMBER.match(h))}
        for s in c.sections:
            if s not in numbers:
                bad.append(f"{c.where(root)}: {found.relative_to(root)} has no section {s}")
        if c.heading and not any(c.heading.lower() in h.lower() for h in hs):
            bad.append(f"{c.where(root)}: {found.relative_to(root)} has no heading {c.heading!r}")
        if c.anchor and c.anchor not in {slug(h) for h in hs}:
            bad.append(f"{c.where(root)}: {found.relative_to(root)} has no anchor #{c.anchor}")
    return bad


# ---- the repository ---------------------------------------------------------------------
def test_every_cited_page_and_section_exists():
    cites = citations(ROOT)
    # Not vacuous: the scan must really find the citations this repository is made of.
    assert sum(c.origin == "code" for c in cites) >= 60, "the scan of code and configs found too few citations"
    assert sum(c.origin == "docs" for c in cites) >= 150, "the scan of the docs found too few citations"
    assert sum(len(c.sections) for c in cites) >= 30, "too few § citations found"
    assert any(c.source == ROOT / "src/homie_common/packet.py" for c in cites)
    assert any(c.source == ROOT / "README.md" and c.text == "docs/protocol.md" for c in cites)
    assert problems(ROOT, cites) == []


def test_no_design_note_names_are_left():
    gone = re.compile(r"(?<![\w/.\-])(DEVICES|PROTOCOL|LOCO|ZENOH|HOMIE|DESIGN)\.md")
    code, docs = scanned(ROOT)
    hits = [f"{p.relative_to(ROOT)}:{_line_of(t, m.start())}" for p in code + docs
            for t in [p.read_text(errors="replace")] for m in gone.finditer(t)]
    assert hits == []


def test_repository_paths_named_in_the_docs_exist():
    """`src/...`, `tests/...`, `bench/...` and the like in README.md and docs/ name real files (globs match)."""
    _, docs = scanned(ROOT)
    pages = [p for p in docs if p == ROOT / "README.md" or p.relative_to(ROOT).parts[0] == "docs"]
    assert len(pages) >= 15
    bad, seen = [], 0
    for page in pages:
        text = page.read_text()
        for m in DOC_PATH.finditer(text):
            path = m.group(1).rstrip(".,:;")
            if any(ch in path for ch in "<>{}") or "..." in path:
                continue  # a placeholder, not a path
            seen += 1
            hit = list(ROOT.glob(path)) if "*" in path else [ROOT / path] if (ROOT / path).exists() else []
            if not hit:
                bad.append(f"{page.relative_to(ROOT)}:{_line_of(text, m.start())}: {path}")
    assert seen >= 80
    assert bad == []


def test_readme_stays_short():
    lines = (ROOT / "README.md").read_text().count("\n")
    assert lines < 220, f"README.md has {lines} lines; move the detail into docs/"


def test_the_index_lists_every_page():
    index = (ROOT / "docs" / "index.md").read_text()
    linked = {m.group(1) for m in MD_LINK.finditer(index)}
    pages = sorted(p.name for p in (ROOT / "docs").glob("*.md") if p.name != "index.md")
    assert len(pages) >= 15
    assert [p for p in pages if p not in linked] == []


def test_benchmarks_page_is_what_the_results_give():
    spec = importlib.util.spec_from_file_location("make_docs", ROOT / "bench" / "make_docs.py")
    make_docs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_docs)
    text = make_docs.render(ROOT / "bench" / "results")
    assert "## Command packet codec" in text and "| encode |" in text
    assert (ROOT / "docs" / "benchmarks.md").read_text() == text, "run: python bench/make_docs.py"


# ---- the checker itself -----------------------------------------------------------------
def _fake_repo(tmp_path: Path) -> Path:
    (tmp_path / "docs").mkdir()
    (tmp_path / "src" / "pkg").mkdir(parents=True)
    (tmp_path / "docs" / "real.md").write_text("# Real\n\n## 1. One\n\n### 1.2 Two\n\n## Video frame\n")
    (tmp_path / "docs" / "index.md").write_text(
        "See [real](real.md), [gone](gone.md), [anchor](real.md#video-frame), [bad anchor](real.md#nope)\n"
        "and real.md §1.2, real.md §3, `docs/real.md`.\n")
    (tmp_path / "src" / "pkg" / "mod.py").write_text(
        '"""Cites docs/real.md §1.2 and docs/real.md "Video frame", docs/real.md "Audio frame",\n'
        'docs/real.md §9.9, and a note that is gone: NOTES.md, and docs/missing.md."""\n'
        "# https://example.org/blob/main/ELSEWHERE.md is a URL, not a citation\n")
    return tmp_path


def test_the_checker_reports_what_is_missing(tmp_path):
    root = _fake_repo(tmp_path)
    found = problems(root)
    text = "\n".join(found)
    assert "docs/index.md:1: gone.md: no such file" in text
    assert "real.md#nope" in text and "has no anchor #nope" in text
    assert "has no section 3" in text and "has no section 9.9" in text
    assert "has no heading 'Audio frame'" in text
    assert "NOTES.md: no such file" in text and "docs/missing.md: no such file" in text
    assert "ELSEWHERE" not in text
    assert len(found) == 7, found


def test_the_checker_accepts_what_exists(tmp_path):
    root = _fake_repo(tmp_path)
    ok = [c for c in citations(root) if not problems(root, [c])]
    texts = {c.text for c in ok}
    assert {"real.md", "real.md#video-frame", "docs/real.md"} <= texts
    assert any(c.sections == ["1.2"] and c.origin == "code" for c in ok)
    assert any(c.heading == "Video frame" for c in ok)
