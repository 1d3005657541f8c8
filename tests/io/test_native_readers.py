"""bivar's numpy reader (every entry point uses it), against VTK's reader of the same files, and its errors."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bivar.core.errors import MeshError
from bivar.io.foreign import vtk_grid
from bivar.io.grid import grid_to_mesh
from bivar.io.native import read_native, scan_arrays
from bivar.io.readers import read_mesh, read_plot3d
from io_samples import BF_Q, BF_VTU, BF_XYZ, LOX_VTK, LOX_VTU, NOTCH
FIELDS = ("points", "tets", "scalar", "gmag", "gradient", "degenerate")


def vtk_mesh(path, **options):
    """The reference: VTK's reader (in this process: the files are trusted), then the same conversion."""
    return grid_to_mesh(vtk_grid(path), source=str(path), **options)


def assert_same_mesh(a, b):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.scalar_name == b.scalar_name


@pytest.mark.parametrize("path, options", [
    (LOX_VTK, {}), (LOX_VTU, {}), (NOTCH, {}), (BF_VTU, {}),
    (BF_VTU, {"scalar": "Momentum:1", "gmag": "VelocityMagnitude"}),
    (NOTCH, {"scalar": "Nodal Stress-0"}),
])
def test_samples_match_vtk(path, options):
    assert_same_mesh(read_native(path, **options), vtk_mesh(path, **options))
    assert_same_mesh(read_mesh(path, **options), read_native(path, **options))  # one reader for all


def test_plot3d_is_the_shared_numpy_reader():
    progress = []
    a = read_native(BF_XYZ, progress=progress.append)  # solution guessed: bluntfinq.bin
    assert_same_mesh(a, read_plot3d(BF_XYZ, BF_Q))
    assert progress[-1] == 1.0
    assert_same_mesh(read_native(BF_XYZ, q=BF_Q, scalar="Pressure"),
                     read_plot3d(BF_XYZ, BF_Q, scalar="Pressure"))


def _written(tmp_path):
    """The notched plate (hexahedra + wedges, with a cell array) in every layout VTK writes."""
    import pyvista as pv
    from vtkmodules.vtkIOLegacy import vtkUnstructuredGridWriter
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridWriter
    grid = pv.read(NOTCH)
    grid.cell_data["cell_id"] = np.arange(grid.n_cells, dtype=np.float32)
    files = []
    for mode, header, compressor, encode in [
            ("Ascii", 64, "None", False), ("Binary", 32, "None", False), ("Binary", 64, "None", False),
            ("Binary", 32, "ZLib", False), ("Binary", 64, "LZMA", False),
            ("Appended", 64, "ZLib", False), ("Appended", 32, "None", False),
            ("Appended", 64, "ZLib", True), ("Appended", 32, "None", True)]:
        w = vtkXMLUnstructuredGridWriter()
        path = tmp_path / f"{mode}_{header}_{compressor}_{'b64' if encode else 'raw'}.vtu"
        w.SetInputData(grid)
        w.SetFileName(str(path))
        getattr(w, f"SetDataModeTo{mode}")()
        getattr(w, f"SetHeaderTypeToUInt{header}")()
        getattr(w, f"SetCompressorTypeTo{compressor}")()
        w.SetEncodeAppendedData(encode)
        w.Write()
        files.append(path)
    for binary, version in [(False, 51), (True, 42), (False, 42)]:
        w = vtkUnstructuredGridWriter()
        path = tmp_path / f"legacy_{'bin' if binary else 'ascii'}_{version}.vtk"
        w.SetInputData(grid)
        w.SetFileName(str(path))
        w.SetFileTypeToBinary() if binary else w.SetFileTypeToASCII()
        if version == 42:
            w.SetFileVersion(42)
        w.Write()
        files.append(path)
    return files


def test_every_written_layout(tmp_path):
    for path in _written(tmp_path):
        for scalar in (None, "cell_id"):  # a point array and an averaged cell array
            a, b = read_native(path, scalar=scalar), vtk_mesh(path, scalar=scalar)
            assert_same_mesh(a, b)


def test_multiple_pieces(tmp_path):
    # Two pieces, written by hand: the second numbers its points from 0 again.
    pts = "0 0 0 1 0 0 0 1 0 0 0 1"
    piece = ('<Piece NumberOfPoints="4" NumberOfCells="1"><PointData Scalars="s">'
             '<DataArray type="Float64" Name="s" format="ascii">{s}</DataArray></PointData>'
             '<Points><DataArray type="Float32" NumberOfComponents="3" format="ascii">{p}</DataArray></Points>'
             '<Cells><DataArray type="Int32" Name="connectivity" format="ascii">0 1 2 3</DataArray>'
             '<DataArray type="Int32" Name="offsets" format="ascii">4</DataArray>'
             '<DataArray type="UInt8" Name="types" format="ascii">10</DataArray></Cells></Piece>')
    path = tmp_path / "pieces.vtu"
    path.write_text('<?xml version="1.0"?><VTKFile type="UnstructuredGrid" version="1.0">'
                    f'<UnstructuredGrid>{piece.format(s="0 1 2 3", p=pts)}'
                    f'{piece.format(s="4 5 6 7", p="5 0 0 6 0 0 5 1 0 5 0 1")}</UnstructuredGrid></VTKFile>')
    mesh = read_native(path)
    assert (mesh.n_points, mesh.n_tets) == (8, 2)
    np.testing.assert_array_equal(mesh.scalar, np.arange(8.0))
    assert sorted(mesh.tets[1]) == [4, 5, 6, 7]


def test_scan_arrays():
    names = [n for n, _ in scan_arrays(BF_VTU)]
    assert names[0] == "Density"  # the active scalars first
    assert {"Momentum:0", "Momentum:magnitude", "Pressure"} <= set(names)
    assert "Momentum:2" in [n for n, _ in scan_arrays(BF_XYZ)]


def test_no_pyvista_needed(tmp_path):
    # The add-on's reader path with pyvista, VTK and matplotlib made unimportable.
    code = ("import sys\n"
            "for m in ('pyvista', 'vtk', 'vtkmodules', 'matplotlib', 'scipy', 'meshio', 'bpy'):\n"
            "    sys.modules[m] = None\n"
            "from bivar.io.native import read_native\n"
            f"m = read_native({str(NOTCH)!r}); print(m.n_tets)\n"
            f"m = read_native({str(BF_XYZ)!r}); print(m.n_tets)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["13140", "224874"]


# --------------------------------------------------------------------------
# Bad files: one MeshError that says what is wrong
# --------------------------------------------------------------------------

def _bytes(path):
    return Path(path).read_bytes()


def _tri_vtu():
    """Three points and one cell, in ascii."""
    return ('<?xml version="1.0"?><VTKFile type="UnstructuredGrid" version="1.0"><UnstructuredGrid>'
            '<Piece NumberOfPoints="3" NumberOfCells="1"><PointData><DataArray type="Float32" Name="s" '
            'format="ascii">0 1 2</DataArray></PointData><Points><DataArray type="Float32" '
            'NumberOfComponents="3" format="ascii">0 0 0 1 0 0 0 1 0</DataArray></Points><Cells>'
            '<DataArray type="Int32" Name="connectivity" format="ascii">{conn}</DataArray>'
            '<DataArray type="Int32" Name="offsets" format="ascii">{size}</DataArray>'
            '<DataArray type="UInt8" Name="types" format="ascii">{kind}</DataArray></Cells></Piece>'
            '</UnstructuredGrid></VTKFile>')


def _corrupt_zlib():
    raw = bytearray(_bytes(LOX_VTU))
    start = raw.index(b"eNr")  # the first zlib stream in base64
    raw[start + 40:start + 60] = b"A" * 20
    return bytes(raw)


BAD = {
    "empty.vtu": (b"", "neither an XML VTK file nor a legacy VTK file"),
    "truncated.vtu": (_bytes(LOX_VTU)[:20000], "not a valid XML VTK file"),
    "zlib.vtu": (_corrupt_zlib(), "is corrupt"),
    "base64.vtu": (_bytes(LOX_VTU).replace(b"eNr", b"e#r", 1), "invalid base64"),
    "polydata.vtu": (_bytes(LOX_VTU).replace(b'type="UnstructuredGrid"', b'type="PolyData"', 1),
                     "a VTK XML PolyData file, which bivar's own reader"),
    "lz4.vtu": (_bytes(LOX_VTU).replace(b"vtkZLibDataCompressor", b"vtkLZ4DataCompressor"),
                "an LZ4-compressed VTK XML file"),
    "triangles.vtu": (_tri_vtu().format(conn="0 1 2", size=3, kind=5).encode(), "2D-only mesh"),
    "index.vtu": (_tri_vtu().format(conn="0 1 2 7", size=4, kind=10).encode(),
                  "refers to point indices outside 0..2"),
    "truncated.vtk": (_bytes(LOX_VTK)[:100000], "file ends early"),
    "points.vtk": (b"# vtk DataFile Version 3.0\nx\nASCII\nDATASET STRUCTURED_POINTS\n",
                   "no DIMENSIONS line"),
    "polydata.vtk": (b"# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\n",
                     "a legacy VTK POLYDATA dataset"),
    "format.vtk": (b"# vtk DataFile Version 3.0\nx\nBINARYISH\nDATASET UNSTRUCTURED_GRID\n",
                   "the line after the title must say ASCII or BINARY, got 'BINARYISH'"),
    "title.vtk": (b"# vtk DataFile Version 3.0\nx\n", "must say ASCII or BINARY, got '' (the file ends there)"),
    "ascii.vtk": (b"# vtk DataFile Version 3.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n"
                  b"0 0 0 1 0 0 0 1 0 0 0 x\n", "not a number"),
    "mesh.obj": (b"v 0 0 0\n", "an OBJ surface file, which bivar's own reader"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_files(tmp_path, name):
    data, message = BAD[name]
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(MeshError, match=None) as info:
        read_native(path)
    assert message in str(info.value), str(info.value)
    assert str(path) in str(info.value)
    if "bivar's own reader" in message:  # a format for VTK: Blender's message says how to convert it
        assert f"bivar convert {path} " in str(info.value)


def test_bad_requests(tmp_path):
    with pytest.raises(MeshError, match="file not found"):
        read_native(tmp_path / "missing.vtu")
    with pytest.raises(MeshError, match="is a directory"):
        read_native(tmp_path)
    with pytest.raises(MeshError, match="no array named 'Nope'.*'Pressure'"):
        read_native(LOX_VTU, scalar="Nope")
    lonely = tmp_path / "lonely.bin"
    lonely.write_bytes(_bytes(BF_XYZ))
    with pytest.raises(MeshError, match="no solution"):
        read_native(lonely)
