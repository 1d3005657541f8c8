"""The fuzz campaign over every reader (fixed seed, a fixed count) and the regression corpus.

The campaign itself is `reader_fuzz` (this folder; run it by hand for longer:
``.venv/bin/python -m tests.io.reader_fuzz --minutes 3``). Here: 8,000
mutants of the numpy reader's seeds, read in this process, and 16 of the
Exodus seed, each read by VTK in a child process; then every file in
``corpus/`` (inputs that once ended in a traceback or a crash, and the
issue's examples) through the command line's and Blender's entry points.
"""
from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import pytest

import reader_fuzz as fuzz
from bivar.core.errors import BivarError
from bivar.io.native import read_native
from bivar.io.readers import read_mesh

#: numpy's RuntimeWarnings (overflow, invalid values) are failures too: a reader either accepts an
#: input quietly or refuses it by name, never with a warning on stderr.
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

NUMPY_INPUTS = 8000
VTK_INPUTS = 16
NUMPY_SEEDS = [n for n, _ in fuzz.seed_files() if not n.endswith(".e")]


def _report(failures) -> str:
    return "\n".join(f"input {i} of {name} ({what}): {detail}  -- reproduce: "
                     f"python -m tests.io.reader_fuzz --seed 1 --show {i}"
                     for i, name, what, detail in failures[:10])


def test_mutants_are_reproducible():
    a = [data for _, _, data, _ in itertools.islice(fuzz.inputs(1, names=NUMPY_SEEDS), 60)]
    b = [next(fuzz.inputs(1, k, names=NUMPY_SEEDS))[2] for k in range(60)]
    assert a == b
    assert len(set(a)) > 55  # and they differ from one another


def test_seeds_cover_every_reader_and_read_cleanly(tmp_path):
    readers = {fuzz.reader_of(name, data) for name, data in fuzz.seed_files()}
    assert readers == {".vtu", ".vts", ".vtr", ".vti", "PLOT3D", "Exodus (VTK child)",
                       "legacy .vtk unstructured_grid", "legacy .vtk structured_grid",
                       "legacy .vtk rectilinear_grid", "legacy .vtk structured_points"}
    for name, data in fuzz.seed_files():
        if not name.endswith((".q", ".e")):
            outcome, detail = fuzz.read_input(name, data, tmp_path)
            assert outcome == "accepted", (name, detail)


def test_numpy_reader_only_raises_project_errors():
    counts, failures, _ = fuzz.campaign(seed=1, count=NUMPY_INPUTS, names=NUMPY_SEEDS)
    print("\n" + fuzz.table(counts))
    assert not failures, _report(failures)
    assert sum(c["inputs"] for c in counts.values()) == NUMPY_INPUTS
    for reader, c in counts.items():
        # Each reader both takes some mutants and refuses others: the mutations reach its checks.
        assert c["accepted"] > 0 and c["project errors"] > 0, (reader, c)
        assert c["accepted"] + c["project errors"] == c["inputs"]


def test_vtk_child_process_survives_its_mutants():
    names = [n for n, _ in fuzz.seed_files() if n.endswith(".e")]
    counts, failures, _ = fuzz.campaign(seed=1, count=VTK_INPUTS, names=names)
    print("\n" + fuzz.table(counts))
    assert not failures, _report(failures)
    c = counts["Exodus (VTK child)"]
    assert c["inputs"] == VTK_INPUTS and c["accepted"] > 0 and c["project errors"] > 0


# --------------------------------------------------------------------------
# Regression corpus
# --------------------------------------------------------------------------

CORPUS = sorted(p for p in fuzz.CORPUS.iterdir() if p.suffix != ".md")


def _companion(path: Path) -> Path:
    """The seed a PLOT3D corpus file pairs with: `...-plain.q` -> seeds/plain.xyz."""
    stem = path.stem.rsplit("-", 1)[-1]
    return fuzz.SEEDS / (stem + (".q" if path.suffix == ".xyz" else ".xyz"))


@pytest.mark.parametrize("path", CORPUS, ids=[p.name for p in CORPUS])
def test_corpus_input_ends_in_a_mesh_or_a_project_error(path):
    if path.suffix in (".xyz", ".q"):
        other = _companion(path)
        xyz, q = (path, other) if path.suffix == ".xyz" else (other, path)
        calls = [lambda: read_native(xyz, q=q)]
    else:
        calls = [lambda: read_native(path), lambda: read_mesh(path)]
    for call in calls:
        try:
            call()
        except BivarError as exc:
            message = str(exc)
            assert "\n" not in message and str(path.name) in message
            if path.name.startswith("issue10-") and path.suffix in (".vtu", ".vtk"):
                assert "VTK" not in message  # read by the numpy reader, not handed to VTK


def test_corpus_holds_the_issue_examples():
    names = {p.name for p in CORPUS}
    assert {"issue10-legacy-cut-at-100-bytes.vtk", "issue10-1e12-points.vtu",
            "issue10-huge-NumberOfComponents.vtu", "issue10-1e12-points.vtp",
            "issue10-huge-NumberOfComponents.vtp"} <= names
    assert sum(n.startswith("fuzz-") for n in names) >= 30


@pytest.mark.parametrize("name, message", [
    ("issue10-legacy-cut-at-100-bytes.vtk", "malformed FIELD array line"),
    ("issue10-1e12-points.vtu", "1000000000000"),
    ("issue10-huge-NumberOfComponents.vtu", "of 1000000000 Float64 values"),
    ("issue10-1e12-points.vtp", "memory limit"),  # VTK's std::bad_alloc, in the child
])
def test_cli_ends_the_issue_examples_in_one_line(name, message):
    done = subprocess.run([sys.executable, "-m", "bivar.cli", "info", str(fuzz.CORPUS / name)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bivar: error: "), done.stderr
    assert message in lines[0]
