"""Structured grids (.vts, .vtr, .vti; legacy STRUCTURED_GRID, RECTILINEAR_GRID, STRUCTURED_POINTS)
read by bivar's numpy reader, against VTK's own reader of the same VTK-written files."""
from __future__ import annotations

import shlex
from pathlib import Path

import numpy as np
import pytest

from bivar.core import limits
from bivar.core.errors import CostError, MeshError
from bivar.core.mesh import signed_volumes
from bivar.io.foreign import vtk_grid
from bivar.io.grid import NotNative, grid_to_mesh
from bivar.io.native import read_native

pv = pytest.importorskip("pyvista")
from vtkmodules import vtkIOXML as xml  # noqa: E402
from vtkmodules.vtkIOLegacy import vtkDataSetWriter  # noqa: E402

MODES = ("ascii", "binary", "appended", "appended-base64", "zlib", "lzma", "pieces")


def _grids():
    image = pv.ImageData(dimensions=(5, 4, 6), spacing=(0.5, 1.0, 2.0), origin=(1.0, 2.0, 3.0))
    image.direction_matrix = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    rect = pv.RectilinearGrid(np.array([0.0, 1.0, 3.0, 4.5, 5.0]), np.array([0.0, 0.5, 2.0, 3.0]),
                              np.array([0.0, 1.0, 2.0, 4.0, 5.0, 7.0]))
    x, y, z = np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 2, 4), np.linspace(0, 1, 6), indexing="ij")
    curvi = pv.StructuredGrid(x + 0.2 * y, y, z + 0.1 * x ** 2)
    out = {}
    for name, grid in (("image", image), ("rect", rect), ("curvi", curvi)):
        p = np.asarray(grid.points)
        grid.point_data["f"] = np.sin(p[:, 0]) + p[:, 1] * p[:, 2]
        grid.point_data["v"] = p * [1.0, -1.0, 2.0]
        grid.cell_data["c"] = np.arange(grid.n_cells, dtype=np.float32) ** 1.5
        out[name] = grid
    return out


WRITERS = {"image": (".vti", xml.vtkXMLImageDataWriter), "rect": (".vtr", xml.vtkXMLRectilinearGridWriter),
           "curvi": (".vts", xml.vtkXMLStructuredGridWriter)}


def _write_xml(grid, path, writer, mode):
    w = writer()
    w.SetFileName(str(path))
    w.SetInputData(grid)
    w.SetCompressorTypeToNone()
    {"ascii": w.SetDataModeToAscii, "binary": w.SetDataModeToBinary}.get(mode, w.SetDataModeToAppended)()
    w.SetEncodeAppendedData(mode == "appended-base64")
    if mode == "zlib":
        w.SetCompressorTypeToZLib()
    if mode == "lzma":
        w.SetCompressorTypeToLZMA()
        w.SetHeaderTypeToUInt64()
    if mode == "pieces":
        w.SetNumberOfPieces(3)
    w.Write()


def _assert_same(path, scalar):
    mesh = read_native(path, scalar=scalar)
    ref = grid_to_mesh(vtk_grid(path), scalar=scalar, source=str(path))
    assert (mesh.n_points, mesh.n_tets) == (ref.n_points, ref.n_tets)
    np.testing.assert_allclose(mesh.points, ref.points, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(mesh.scalar, ref.scalar, rtol=1e-6)
    # Freudenthal here, VTK's hexahedra split by the minimum-index rule there: same volume.
    assert np.abs(signed_volumes(mesh.points, mesh.tets)).sum() == \
        pytest.approx(np.abs(signed_volumes(ref.points, ref.tets)).sum(), rel=1e-12)
    return mesh


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", sorted(WRITERS))
def test_xml_structured_matches_vtk(tmp_path, name, mode):
    grid = _grids()[name]
    suffix, writer = WRITERS[name]
    path = tmp_path / f"{name}{suffix}"
    _write_xml(grid, path, writer, mode)
    if mode == "pieces":
        assert path.read_bytes().count(b"<Piece") == 3
    for scalar in ("f", "c", "v:2"):
        mesh = _assert_same(path, scalar)
    assert mesh.n_tets == 6 * grid.n_cells
    assert any("Freudenthal" in note for note in mesh.notes)


@pytest.mark.parametrize("version, binary", [(42, False), (42, True), (51, False), (51, True)])
@pytest.mark.parametrize("name", sorted(WRITERS))
def test_legacy_structured_matches_vtk(tmp_path, name, version, binary):
    grid = _grids()[name]
    path = tmp_path / f"{name}.vtk"
    w = vtkDataSetWriter()
    w.SetFileName(str(path))
    w.SetInputData(grid)
    w.SetFileVersion(version)
    w.SetFileTypeToBinary() if binary else w.SetFileTypeToASCII()
    w.Write()
    dataset = {"image": b"STRUCTURED_POINTS", "rect": b"RECTILINEAR_GRID", "curvi": b"STRUCTURED_GRID"}[name]
    assert dataset in path.read_bytes()[:200]
    for scalar in ("f", "c", "v:magnitude"):
        _assert_same(path, scalar)


def test_flat_grid_is_2d_only(tmp_path):
    image = pv.ImageData(dimensions=(4, 4, 1))
    image.point_data["f"] = np.arange(16.0)
    for suffix in (".vti", ".vtk"):
        image.save(tmp_path / f"flat{suffix}")
        with pytest.raises(MeshError, match="2D-only mesh"):
            read_native(tmp_path / f"flat{suffix}")


def test_legacy_header_with_blank_lines(tmp_path):
    # VTK reads the format as the next word after the title; blank lines there are fine.
    path = tmp_path / "blank.vtk"
    path.write_text("# vtk DataFile Version 3.0\ntitle\n\nASCII\nDATASET STRUCTURED_POINTS\n"
                    "DIMENSIONS 2 2 2\nORIGIN 0 0 0\nSPACING 1 1 1\nPOINT_DATA 8\n"
                    "SCALARS s float 1\nLOOKUP_TABLE default\n0 1 2 3 4 5 6 7\n")
    m = read_native(path)
    assert m.n_tets == 6 and m.scalar_name == "s"


def test_no_coordinates_made_before_data(tmp_path):
    # An image declaring 10^12 points with no array behind them is refused without allocating them.
    path = tmp_path / "huge.vtk"
    path.write_text("# vtk DataFile Version 3.0\nx\nASCII\nDATASET STRUCTURED_POINTS\n"
                    "DIMENSIONS 10000 10000 10000\nORIGIN 0 0 0\nSPACING 1 1 1\n")
    with pytest.raises(MeshError, match="no point or cell array"):
        read_native(path)
    path.write_text(path.read_text() + "POINT_DATA 1000000000000\nSCALARS s float\n0 1 2\n")
    with pytest.raises(MeshError, match="file ends after 3 of 1000000000000 values"):
        read_native(path)


@pytest.mark.parametrize("suffix, text", [
    (".vtp", '<?xml version="1.0"?><VTKFile type="PolyData"><PolyData/></VTKFile>'),
    (".vtk", "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 0 float\n"),
    (".exo", "CDF\x01"),
])
def test_other_formats_name_the_convert_command(tmp_path, suffix, text):
    path = tmp_path / f"other{suffix}"
    path.write_text(text)
    with pytest.raises(NotNative) as info:
        read_native(path)
    message = str(info.value)
    assert f"bivar convert {path} {path.with_suffix('.vtu')}" in message
    if suffix == ".exo":   # an Exodus file's time steps: the command that writes every one, and a .pvd
        assert f"{shlex.quote(str(path.with_name('other_####.vtu')))} writes each" in message and "other.pvd" in message
    else:
        assert message.endswith(".vtu")


PYVISTA_EXAMPLES = Path(pv.__file__).parent / "examples"


@pytest.mark.parametrize("name", ["rectilinear.vtk", "uniform.vtk", "hexbeam.vtk"])
def test_files_shipped_with_pyvista(name):
    # Files nobody here wrote: the same mesh and the same default scalar as VTK's reader gives.
    path = PYVISTA_EXAMPLES / name
    mesh = read_native(path)
    ref = grid_to_mesh(vtk_grid(path), source=str(path))
    assert mesh.scalar_name == ref.scalar_name
    assert (mesh.n_points, mesh.n_tets) == (ref.n_points, ref.n_tets)
    np.testing.assert_allclose(mesh.scalar, ref.scalar)


def test_a_grid_too_large_for_memory_is_refused_before_it_is_split(monkeypatch):
    # channels.vti: 251 x 251 x 101 points, 37.5 million tets (about 16 GB to build).
    monkeypatch.setattr(limits, "available_memory", lambda: 8 << 30)
    with pytest.raises(CostError, match=r"reading 37,500,000 tetrahedra on 6,363,101 points would need "
                                        r"about 16.\d GB of memory, over the limit of 4.29 GB"):
        read_native(PYVISTA_EXAMPLES / "channels.vti")
