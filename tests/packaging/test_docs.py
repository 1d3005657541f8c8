"""The README and docs/: every code block runs, every link resolves, and none leaves the repository.

A ```sh or ```python block runs as it is written, from a scratch folder that
holds links to the checkout's samples/, scripts/, benchmarks/ and .venv/ (so
the commands find what they name, and whatever they write lands in the
scratch folder), with the venv's bin/ first on PATH. A block that must not run
here (it installs, needs Blender, or takes minutes) is marked by an HTML
comment on the line before it, ``<!-- not run: why, and which test runs it
instead -->`` (or the Blender module-mode example's ``<!-- ... runs this block
-->``); the marker must say where the block is tested. docs/api.md's blocks
are run by tests/api/test_docs_api.py (``RUN_BY``).
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from support import ROOT

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
# Their links are checked too (CONTRIBUTING's commands are the developer's: set-up, the suite, benchmarks).
LINKED_PAGES = [*DOCS, ROOT / "CONTRIBUTING.md"]
# Pages whose blocks another test runs (from the repository root, with what they print checked).
RUN_BY = {"api.md": "tests/api/test_docs_api.py"}
FENCE = re.compile(r"^```(\w*)\n(.*?)^```\n", re.S | re.M)
MARKER = re.compile(r"<!--(.*?)-->\s*\Z", re.S)
LINKED = ("samples", "scripts", "benchmarks", ".venv")
BLOCK_SECONDS = 300


def blocks():
    """(file, line, language, code, marker or None) of every fenced block."""
    found = []
    for path in DOCS:
        text = path.read_text(encoding="utf-8")
        for match in FENCE.finditer(text):
            before = text[:match.start()]
            marker = MARKER.search(before)
            line = before.count("\n") + 1
            found.append((path, line, match.group(1), match.group(2), marker.group(1).strip() if marker else None))
    return found


RUNNABLE = [b for b in blocks() if b[2] in ("sh", "python") and b[4] is None and b[0].name not in RUN_BY]


def test_every_marked_block_says_where_it_is_tested():
    marked = [b for b in blocks() if b[2] in ("sh", "python") and b[4] is not None]
    assert marked, "the README's set-up command and the Blender example are marked"
    for path, line, _, _, marker in marked:
        assert marker.startswith("not run:") or "runs this block" in marker, (path.name, line, marker)
        assert "tests/" in marker or ".ci/" in marker, f"{path.name}:{line}: the marker names no test: {marker}"


def test_the_docs_have_blocks_that_run():
    """The collection itself works: the command line page's first commands are among the blocks run."""
    assert any(p.name == "cli.md" and "bivar render" in code for p, _, _, code, _ in RUNNABLE)


@pytest.mark.parametrize("path, line, language, code, marker", RUNNABLE,
                         ids=[f"{b[0].name}:{b[1]}" for b in RUNNABLE])
def test_block_runs(path, line, language, code, marker, tmp_path):
    for name in LINKED:
        if (ROOT / name).exists():
            (tmp_path / name).symlink_to(ROOT / name)
    env = {**os.environ, "PATH": f"{ROOT / '.venv' / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}",
           "PYTHONPATH": str(ROOT / "tests")}
    argv = (["bash", "-euo", "pipefail", "-c", code] if language == "sh" else [sys.executable, "-c", code])
    done = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=BLOCK_SECONDS)
    assert done.returncode == 0, (f"{path.name}:{line}: the {language} block exited {done.returncode}\n"
                                  f"{done.stdout[-2000:]}\n{done.stderr[-2000:]}")


LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _anchors(path: Path) -> set:
    """GitHub's anchors of a Markdown file's headings: lower case, punctuation dropped, spaces to '-'."""
    names = set()
    for heading in re.findall(r"^#+ (.+)$", path.read_text(encoding="utf-8"), re.M):
        names.add(re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-"))
    return names


def test_links_resolve_inside_the_repository_or_to_public_pages():
    for path in LINKED_PAGES:
        text = FENCE.sub("", path.read_text(encoding="utf-8"))
        for target in LINK.findall(text):
            where = f"{path.relative_to(ROOT)}: link {target}"
            if re.match(r"[a-z]+:", target):
                assert target.startswith("https://"), where
                continue
            file_part, _, anchor = target.partition("#")
            resolved = (path.parent / file_part).resolve() if file_part else path
            assert resolved.is_relative_to(ROOT), f"{where} leaves the repository"
            assert resolved.exists(), f"{where}: no such file"
            if anchor and resolved.suffix == ".md":
                assert anchor in _anchors(resolved), f"{where}: no heading with that anchor"
