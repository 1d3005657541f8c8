"""docs/table1.md, written by benchmarks/table1.py, lists every row of the paper's Table 1.

Where a stand-in replaces a mesh that is not public, the paper's tet count
is beside ours. Timings are not checked (a shared machine's noise).
"""
from __future__ import annotations

import re
import sys

from support import ROOT

DOCS = ROOT / "docs"


def test_table1_lists_every_row_of_the_paper_with_its_size():


    sys.path.insert(0, str(ROOT / "benchmarks"))
    import table1

    text = (DOCS / "table1.md").read_text(encoding="utf-8")
    rows = [line for line in text.splitlines() if line.startswith("| ") and " | 1d | " in line]
    assert len(rows) == len(table1.PAPER) == 6
    for (name, paper), row in zip(table1.PAPER.items(), rows):
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert name in cells[0], (name, row)
        assert cells[1] == f"{paper[0]:,}", f"{name}: the paper's tet count is not beside ours"
        ours = int(cells[2].replace(",", ""))
        assert abs(ours - paper[0]) <= 2e-4 * paper[0], f"{name}: {ours:,} tets against the paper's {paper[0]:,}"
        assert re.fullmatch(r"[0-9.]+", cells[5]), f"{name}: no FPS measured here"
