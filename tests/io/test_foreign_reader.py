"""Formats only VTK reads, read in a child process: what it gives, and how its crashes, hangs and
memory blow-ups end (one MeshError, this process unharmed); `bivar convert` to a .vtu."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest

import reader_fuzz as fuzz
from bivar.cli import main
from bivar.core.errors import MeshError
from bivar.io import foreign
from bivar.io.grid import NotNative
from bivar.io.native import read_native
from bivar.io.readers import read_mesh
from support import SAMPLES

EXODUS = fuzz.SEEDS / "hexahedron.e"


def test_exodus_through_the_child():
    m = read_mesh(EXODUS)
    assert (m.n_points, m.n_tets) == (8, 6)
    assert "read through VTK in a child process" in m.notes
    with pytest.raises(NotNative, match=r"an Exodus II file, .* bivar convert "):
        read_native(EXODUS)


def test_convert_makes_a_vtu_blender_reads(tmp_path, capsys):
    out = tmp_path / "hexahedron.vtu"
    assert main(["convert", str(EXODUS), str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    a, b = read_native(out), read_mesh(EXODUS)
    for name in ("points", "tets", "scalar"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert main(["convert", str(EXODUS), str(tmp_path / "x.vtk")]) == 2  # only .vtu is written


def test_convert_keeps_every_array_of_a_native_file(tmp_path):
    source = SAMPLES / "notch_stress" / "notch_stress_fixed.vtk"
    out = tmp_path / "notch.vtu"
    assert main(["convert", str(source), str(out)]) == 0
    for scalar in (None, "Nodal Stress:2"):
        a, b = read_native(out, scalar=scalar), read_native(source, scalar=scalar)
        np.testing.assert_array_equal(a.tets, b.tets)
        np.testing.assert_allclose(a.scalar, b.scalar, rtol=1e-7)


def test_a_vtk_crash_is_one_error():
    # The legacy file cut at 100 bytes: SIGSEGV inside VTK (bivar's reader refuses it
    # itself, so it is handed to the child directly here).
    with pytest.raises(MeshError, match=r"VTK crashed reading this file \(SIG"):
        foreign.read_foreign(fuzz.CORPUS / "issue10-legacy-cut-at-100-bytes.vtk")


def test_bad_alloc_and_huge_components_hit_the_memory_limit():
    for name in ("issue10-1e12-points.vtp", "issue10-huge-NumberOfComponents.vtp"):
        with pytest.raises(MeshError, match="memory limit"):
            read_mesh(fuzz.CORPUS / name)


def test_a_hang_is_stopped():
    with pytest.raises(MeshError, match="did not finish reading this file within 0 s"):
        foreign.read_foreign(EXODUS, timeout=0.05)


@pytest.mark.parametrize("code, stderr, message", [
    (-11, b"", "VTK crashed reading this file (SIGSEGV)"),
    (-8, b"", "(SIGFPE)"),
    (-6, b"terminate called after throwing an instance of 'std::bad_alloc'", "memory limit"),
    (1, b"Traceback\nImportError: no vtk", "the VTK reader process failed: ImportError: no vtk"),
])
def test_child_endings(tmp_path, code, stderr, message):
    done = subprocess.CompletedProcess([], code, b"", stderr)
    with pytest.raises(MeshError) as info:
        foreign._collect(EXODUS, tmp_path, done, 2 ** 30)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_memory_limit_scales_with_the_file():
    assert foreign.memory_limit(0) == foreign.MEMORY_FLOOR
    assert foreign.memory_limit(2 ** 40) <= max(foreign.MEMORY_FLOOR, foreign._machine_memory() // 2)
