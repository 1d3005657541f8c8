"""Every ```python block of docs/api.md runs, in a fresh folder, from the repository's root (its paths)."""
import os
import re
import runpy
import warnings

import pytest

from support import ROOT

DOC = ROOT / "docs" / "api.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.DOTALL)


def test_the_page_has_examples():
    assert len(BLOCKS) >= 6


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_block_runs(index, tmp_path, monkeypatch):
    # The blocks name samples/... as a reader in the repository's root would, and write their pictures
    # beside them: run each from a scratch copy of the root's view (samples linked), so nothing lands in git.
    (tmp_path / "samples").symlink_to(ROOT / "samples")
    monkeypatch.chdir(tmp_path)
    script = tmp_path / f"block_{index}.py"
    script.write_text(BLOCKS[index], encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)   # a block of the docs warns of nothing
        runpy.run_path(os.fspath(script), run_name="__main__")
    written = {p.name for p in tmp_path.iterdir()} - {"samples", script.name}
    for name in re.findall(r'(?:save|savefig)\("([^"]+)"', BLOCKS[index]):
        assert name in written and (tmp_path / name).stat().st_size > 0
