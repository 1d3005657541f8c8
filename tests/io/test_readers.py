"""Readers: the real sample meshes, PLOT3D layouts and every bad-input error."""
from __future__ import annotations


import numpy as np
import pytest

from bivar.core.errors import MeshError
from bivar.core.mesh import signed_volumes
from bivar.core.tetrahedralize import tet_faces
from bivar.io.readers import read_mesh, read_plot3d

import pyvista as pv
from io_samples import BF_Q, BF_VTU, BF_XYZ, LOX_VTK, LOX_VTU, NOTCH


@pytest.fixture(scope="module")
def bluntfin_p3d():
    return read_plot3d(BF_XYZ, BF_Q)


@pytest.fixture(scope="module")
def bluntfin_vtu():
    return read_mesh(BF_VTU)


# --------------------------------------------------------------------------
# Real data
# --------------------------------------------------------------------------

def test_bluntfin_plot3d(bluntfin_p3d):
    m = bluntfin_p3d
    assert (m.n_points, m.n_tets, m.n_degenerate) == (40960, 224874, 213)
    assert m.scalar_name == "Density"
    assert m.scalar.min() == pytest.approx(0.1926, abs=1e-4)
    assert m.scalar.max() == pytest.approx(4.9775, abs=1e-4)
    np.testing.assert_allclose(m.points.min(axis=0), [-7.816, 0, 0], atol=1e-3)
    np.testing.assert_allclose(m.points.max(axis=0), [14.362, 8.328, 5.724], atol=1e-3)
    assert any("484 trailing bytes" in n for n in m.notes)
    assert any("big-endian float32, no record markers" in n for n in m.notes)
    assert np.all(signed_volumes(m.points, m.tets)[~m.degenerate] > 0)


def test_bluntfin_vtu_matches_plot3d(bluntfin_p3d, bluntfin_vtu):
    a, b = bluntfin_p3d, bluntfin_vtu
    assert (b.n_points, b.n_tets, b.n_degenerate) == (40960, 224874, 213)
    assert b.scalar_name == "Density"  # the active scalars
    np.testing.assert_array_equal(a.points, b.points)  # float32 in both files
    np.testing.assert_array_equal(a.scalar, b.scalar)
    # Same tets in the same rows; only degenerate ones may list vertices in another order.
    same_set = np.all(np.sort(a.tets, axis=1) == np.sort(b.tets, axis=1), axis=1)
    assert same_set.all()
    assert np.all((a.tets == b.tets).all(axis=1) | a.degenerate)
    np.testing.assert_array_equal(a.degenerate, b.degenerate)
    np.testing.assert_allclose(a.gmag, b.gmag, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", ["Pressure", "VelocityMagnitude", "MomentumMagnitude",
                                  "StagnationEnergy", "Momentum:2"])
def test_bluntfin_derived_arrays_match_vtk(name):
    # The .vtu holds VTK's own values in float32: agreement is to float32 rounding.
    a = read_plot3d(BF_XYZ, BF_Q, scalar=name)
    grid = pv.read(BF_VTU)
    base, _, comp = name.partition(":")
    ref = np.asarray(grid.point_data[base], dtype=np.float64)
    ref = ref[:, int(comp)] if comp else ref
    np.testing.assert_allclose(a.scalar, ref, rtol=3e-7, atol=1e-6)
    assert a.scalar_name == name


def test_lox_post():
    for path in (LOX_VTU, LOX_VTK):
        m = read_mesh(path)
        assert (m.n_points, m.n_tets, m.n_degenerate) == (2288, 8750, 0)
        assert m.scalar_name == "Pressure"
        assert m.scalar.min() == pytest.approx(0.3554, abs=1e-4)
        assert m.scalar.max() == pytest.approx(1.6412, abs=1e-4)


def _boundary_faces_of_cells(hexes, wedges):
    """(boundary quads, boundary triangles) of the original hex/wedge mesh."""
    quads = np.concatenate([hexes[:, [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5],
                                       [2, 3, 7, 6], [3, 0, 4, 7]]].reshape(-1, 4),
                            wedges[:, [[0, 1, 4, 3], [1, 2, 5, 4], [2, 0, 3, 5]]].reshape(-1, 4)])
    tris = wedges[:, [[0, 1, 2], [3, 4, 5]]].reshape(-1, 3)
    _, qc = np.unique(np.sort(quads, axis=1), axis=0, return_counts=True)
    _, tc = np.unique(np.sort(tris, axis=1), axis=0, return_counts=True)
    return int(np.sum(qc == 1)), int(np.sum(tc == 1))


def test_notch_hex_wedge_split():
    m = read_mesh(NOTCH)
    # 2188 hexahedra x 6 + 4 wedges x 3 = 13,140, the count of VTK's ordered triangulation.
    assert m.n_tets == 13140 and m.n_points == 3537 and m.n_degenerate == 0
    grid = pv.read(NOTCH)
    hexes, wedges = grid.cells_dict[12], grid.cells_dict[13]
    vol = signed_volumes(m.points, m.tets)
    assert np.all(vol > 0)
    # VTK's own cell volumes (the wedges come out negative: their vertex order
    # is the mirror of VTK's convention, so compare magnitudes).
    sizes = np.abs(grid.compute_cell_sizes(length=False, area=False).cell_data["Volume"])
    assert vol.sum() == pytest.approx(sizes.sum(), rel=1e-12)
    faces, counts = tet_faces(m.tets)
    assert counts.max() == 2
    bq, bt = _boundary_faces_of_cells(hexes, wedges)
    assert np.count_nonzero(counts == 1) == 2 * bq + bt
    five = read_mesh(NOTCH, hex_tets=5)
    assert 5 * 2188 + 12 <= five.n_tets < 13140
    assert signed_volumes(five.points, five.tets).sum() == pytest.approx(vol.sum(), rel=1e-12)


def test_multicomponent_array_needs_a_component():
    with pytest.raises(MeshError, match=r"'Nodal Stress' has 6 components.*'Nodal Stress:0'"):
        read_mesh(NOTCH, scalar="Nodal Stress")
    m = read_mesh(NOTCH, scalar="Nodal Stress:0")
    ref = read_mesh(NOTCH, scalar="Nodal Stress-0")
    assert m.scalar_name == "Nodal Stress:0"
    assert m.scalar.shape == (3537,)
    with pytest.raises(MeshError, match="out of range 0..5"):
        read_mesh(NOTCH, scalar="Nodal Stress:6")
    assert ref.scalar_name == "Nodal Stress-0"


def test_unknown_scalar_lists_available():
    with pytest.raises(MeshError, match=r"no array named 'Temp'.*'Pressure'"):
        read_mesh(LOX_VTU, scalar="Temp")
    with pytest.raises(MeshError, match=r"no array named 'Temp'.*'Density'.*'VelocityMagnitude'"):
        read_plot3d(BF_XYZ, BF_Q, scalar="Temp")


def test_named_gmag_array():
    m = read_mesh(BF_VTU, gmag="Pressure")
    np.testing.assert_array_equal(m.gmag, np.asarray(pv.read(BF_VTU).point_data["Pressure"], float))


# --------------------------------------------------------------------------
# Small files written here
# --------------------------------------------------------------------------

def _two_tet_grid(values=None, cell_values=None):
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -2]], float)
    cells = np.array([4, 0, 1, 2, 3, 4, 0, 2, 1, 4])
    grid = pv.UnstructuredGrid(cells, np.full(2, 10, np.uint8), pts)
    grid.point_data["s"] = np.arange(5.0) if values is None else values
    if cell_values is not None:
        grid.cell_data["c"] = cell_values
    return grid


def test_missing_file(tmp_path):
    with pytest.raises(MeshError, match="file not found"):
        read_mesh(tmp_path / "nope.vtu")
    with pytest.raises(MeshError, match="grid file not found"):
        read_plot3d(tmp_path / "nope.xyz", BF_Q)


@pytest.mark.parametrize("name, content", [("bad.vtu", b"garbage\x00\x01"), ("bad.vtk", b"garbage"),
                                           ("bad.xyz", b"1 2 3"), ("bad.vtu", b"")])
def test_unreadable_file_is_one_clean_error(tmp_path, capfd, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(MeshError, match=r"bad\.\w+: "):
        read_mesh(path)
    err = capfd.readouterr().err
    assert "ERR|" not in err and "Traceback" not in err  # VTK's own logging stays quiet


def test_empty_mesh(tmp_path):
    path = tmp_path / "empty.vtu"
    pv.UnstructuredGrid().save(path)
    with pytest.raises(MeshError, match="empty mesh"):
        read_mesh(path)


def test_2d_only_mesh(tmp_path):
    path = tmp_path / "plate.vtu"
    pv.Plane(i_resolution=3, j_resolution=2).triangulate().cast_to_unstructured_grid().save(path)
    with pytest.raises(MeshError, match=r"2D-only mesh.*12 TRIANGLE"):
        read_mesh(path)
    path = tmp_path / "sphere.vtp"
    pv.Sphere().save(path)
    with pytest.raises(MeshError, match="2D-only"):
        read_mesh(path)


def test_out_of_range_point_index(tmp_path):
    path = tmp_path / "bad_index.vtk"
    path.write_text("# vtk DataFile Version 3.0\nbad index\nASCII\nDATASET UNSTRUCTURED_GRID\n"
                    "POINTS 4 float\n0 0 0 1 0 0 0 1 0 0 0 1\n"
                    "CELLS 1 5\n4 0 1 2 9\nCELL_TYPES 1\n10\n"
                    "POINT_DATA 4\nSCALARS s float 1\nLOOKUP_TABLE default\n0 1 2 3\n")
    with pytest.raises(MeshError, match=r"point indices outside 0..3"):
        read_mesh(path)


def test_nonfinite_values_and_drop(tmp_path):
    values = np.array([0.0, 1.0, 2.0, np.nan, 4.0])
    path = tmp_path / "nan.vtu"
    _two_tet_grid(values).save(path)
    with pytest.raises(MeshError, match=r"nan\.vtu: scalar array 's' has 1 non-finite"):
        read_mesh(path)
    m = read_mesh(path, drop_nonfinite=True)
    assert m.n_tets == 1 and m.n_points == 4
    np.testing.assert_array_equal(m.scalar, [0.0, 1.0, 2.0, 4.0])
    assert any("dropped 1 tetrahedra" in n for n in m.notes)


def test_cell_data_is_averaged_to_points(tmp_path):
    path = tmp_path / "cells.vtu"
    _two_tet_grid(cell_values=np.array([10.0, 20.0])).save(path)
    m = read_mesh(path, scalar="c")
    # Points 0, 1, 2 touch both tets, 3 only the first, 4 only the second.
    np.testing.assert_allclose(m.scalar, [15, 15, 15, 10, 20])
    assert any("averaged to points" in n for n in m.notes)


def test_default_scalar_is_first_point_array_without_active(tmp_path):
    path = tmp_path / "two.vtk"
    path.write_text("# vtk DataFile Version 3.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\n"
                    "POINTS 4 float\n0 0 0 1 0 0 0 1 0 0 0 1\nCELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\n"
                    "POINT_DATA 4\nFIELD f 2\nfirst 1 4 float\n1 2 3 4\nsecond 1 4 float\n5 6 7 8\n")
    m = read_mesh(path)
    assert m.scalar_name == "first"
    np.testing.assert_array_equal(m.scalar, [1, 2, 3, 4])


def test_image_data_voxels_and_unused_points(tmp_path):
    img = pv.ImageData(dimensions=(3, 3, 3), spacing=(0.5, 1.0, 2.0))
    img.point_data["f"] = img.points @ np.array([1.0, -2.0, 0.5])
    path = tmp_path / "img.vti"
    img.save(path)
    m = read_mesh(path)
    assert m.n_tets == 8 * 6
    assert signed_volumes(m.points, m.tets).sum() == pytest.approx(1.0 * 2.0 * 4.0)
    np.testing.assert_allclose(m.gradient, np.tile([1.0, -2.0, 0.5], (27, 1)), atol=1e-12)
    assert any("8 hexahedra of the 3 x 3 x 3 structured grid split into 48 tets" in n for n in m.notes)


def test_mixed_cells_with_2d_cells_and_quadratic_tet(tmp_path):
    # One hexahedron, a pyramid on top, a quad (2D, dropped), a quadratic tet
    # beside it (reduced to corners), and an unused point.
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1],
                    [0, 1, 1], [0.5, 0.5, 2], [9, 9, 9],
                    [3, 0, 0], [4, 0, 0], [3, 1, 0], [3, 0, 1]], float)
    mids = np.arange(14, 20)
    pts = np.vstack([pts, np.full((6, 3), 3.2)])
    cells = np.concatenate([[8, 0, 1, 2, 3, 4, 5, 6, 7], [5, 4, 5, 6, 7, 8], [4, 0, 1, 5, 4],
                            [10, 10, 11, 12, 13, *mids]])
    types = np.array([12, 14, 9, 24], np.uint8)
    grid = pv.UnstructuredGrid(cells, types, pts)
    grid.point_data["s"] = pts[:, 2]
    path = tmp_path / "mixed.vtu"
    grid.save(path)
    m = read_mesh(path)
    assert m.n_tets == 6 + 2 + 1
    assert m.n_points == 9 + 4  # the unused point and the 6 mid-edge nodes are gone
    assert signed_volumes(m.points, m.tets).sum() == pytest.approx(1 + 1 / 3 + 1 / 6)
    notes = " | ".join(m.notes)
    assert "dropped 1 cells" in notes and "QUAD" in notes
    assert "quadratic tetra" in notes
    assert "dropped 7 points" in notes
    np.testing.assert_allclose(m.gradient[m.tets[0]], [[0, 0, 1]] * 4, atol=1e-12)


def test_multiblock_is_merged(tmp_path):
    a = pv.ImageData(dimensions=(2, 2, 2)).cast_to_unstructured_grid()
    b = pv.ImageData(dimensions=(2, 2, 2), origin=(1, 0, 0)).cast_to_unstructured_grid()
    for g in (a, b):
        g.point_data["s"] = g.points[:, 0].copy()
    path = tmp_path / "blocks.vtm"
    pv.MultiBlock([a, b]).save(path)
    m = read_mesh(path)
    assert m.n_tets == 12
    assert m.n_points == 12  # the 4 shared points are joined
    assert any("merged 2 blocks" in n for n in m.notes)
    np.testing.assert_allclose(m.gmag, 1.0)


def _gmsh_text():
    return ("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n5\n"
            "1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 0 0 -2\n$EndNodes\n"
            "$Elements\n2\n1 4 2 0 1 1 2 3 4\n2 4 2 0 1 1 3 2 5\n$EndElements\n"
            "$NodeData\n1\n\"T\"\n1\n0.0\n3\n0\n1\n5\n1 0.0\n2 1.0\n3 2.0\n4 3.0\n5 4.0\n$EndNodeData\n")


def test_gmsh_msh_through_meshio(tmp_path):
    path = tmp_path / "two.msh"
    path.write_text(_gmsh_text())
    m = read_mesh(path, scalar="T")
    assert m.n_tets == 2 and m.n_points == 5
    np.testing.assert_array_equal(m.scalar, np.arange(5.0))


# --------------------------------------------------------------------------
# PLOT3D layouts
# --------------------------------------------------------------------------

def _plot3d_arrays(dims=(3, 4, 2), seed=5):
    rng = np.random.default_rng(seed)
    n = int(np.prod(dims))
    i, j, k = np.meshgrid(*[np.arange(d, dtype=float) for d in dims], indexing="ij")
    xyz = np.stack([a.ravel("F") for a in (i, j, k)])  # (3, n), i fastest
    xyz = xyz + rng.uniform(-0.1, 0.1, xyz.shape)
    q = np.vstack([rng.uniform(0.5, 2, n), rng.normal(size=(3, n)), rng.uniform(5, 9, n)])
    return dims, xyz, q


def _write_plot3d(tmp_path, dims, xyz, q, endian=">", ftype="f4", markers=False, multi=False,
                  iblank=False, trailing=0):
    i4, f = np.dtype(endian + "i4"), np.dtype(endian + ftype)

    def record(payload: bytes) -> bytes:
        if not markers:
            return payload
        m = np.array([len(payload)], i4).tobytes()
        return m + payload + m

    head = (record(np.array([1], i4).tobytes()) if multi else b"") + record(np.array(dims, i4).tobytes())
    body = xyz.astype(f).tobytes() + (np.ones(xyz.shape[1], i4).tobytes() if iblank else b"")
    gx, gq = tmp_path / "g.xyz", tmp_path / "g.q"
    gx.write_bytes(head + record(body) + b"\0" * trailing)
    gq.write_bytes(head + record(np.array([0.5, 0.0, 1e6, 0.0], f).tobytes())
                   + record(q.astype(f).tobytes()) + b"\0" * trailing)
    return gx, gq


@pytest.mark.parametrize("layout", [
    dict(), dict(endian="<"), dict(ftype="f8"), dict(markers=True), dict(endian="<", ftype="f8", markers=True),
    dict(multi=True), dict(multi=True, markers=True), dict(iblank=True), dict(trailing=40),
])
def test_plot3d_layouts_are_detected(tmp_path, layout):
    dims, xyz, q = _plot3d_arrays()
    gx, gq = _write_plot3d(tmp_path, dims, xyz, q, **layout)
    dtype = np.float64 if layout.get("ftype") == "f8" else np.float32
    m = read_plot3d(gx, gq, scalar="Pressure")
    assert m.n_tets == 6 * 2 * 3 * 1
    np.testing.assert_array_equal(m.points, xyz.T.astype(dtype).astype(float))
    qq = q.astype(dtype).astype(float)
    p = 0.4 * (qq[4] - 0.5 * (qq[1] ** 2 + qq[2] ** 2 + qq[3] ** 2) / qq[0])
    np.testing.assert_allclose(m.scalar, p, rtol=1e-12)
    v = read_plot3d(gx, gq, scalar="VelocityMagnitude").scalar
    np.testing.assert_allclose(v, np.linalg.norm(qq[1:4], axis=0) / qq[0], rtol=1e-12)


@pytest.mark.parametrize("which, content, message", [
    ("xyz", b"", "too short"),
    ("xyz", b"\0\0\0\x28\0\0", "too short"),
    ("xyz", None, "not a whole-grid binary PLOT3D grid"),  # grid data cut short
    ("q", b"", "too short"),
    ("q", None, "not a whole-grid binary PLOT3D solution"),
])
def test_plot3d_bad_files(tmp_path, which, content, message):
    dims, xyz, q = _plot3d_arrays()
    gx, gq = _write_plot3d(tmp_path, dims, xyz, q)
    target = gx if which == "xyz" else gq
    target.write_bytes(content if content is not None else target.read_bytes()[:-20])
    with pytest.raises(MeshError, match=message):
        read_plot3d(gx, gq)


def test_plot3d_q_for_another_grid(tmp_path):
    dims, xyz, q = _plot3d_arrays()
    gx, _ = _write_plot3d(tmp_path, dims, xyz, q)
    other = tmp_path / "other"
    other.mkdir()
    dims2, xyz2, q2 = _plot3d_arrays(dims=(2, 2, 2))
    _, gq2 = _write_plot3d(other, dims2, xyz2, q2)
    with pytest.raises(MeshError, match=r"dims \(2, 2, 2\) do not match the grid's \(3, 4, 2\)"):
        read_plot3d(gx, gq2)


def test_plot3d_nonfinite_density(tmp_path):
    dims, xyz, q = _plot3d_arrays()
    q[0, 5] = 0.0  # zero density: velocity and pressure are inf there
    gx, gq = _write_plot3d(tmp_path, dims, xyz, q)
    read_plot3d(gx, gq, scalar="Density")  # fine
    with pytest.raises(MeshError, match=r"'VelocityMagnitude' has 1 non-finite"):
        read_plot3d(gx, gq, scalar="VelocityMagnitude")
    m = read_plot3d(gx, gq, scalar="VelocityMagnitude", drop_nonfinite=True)
    assert m.n_tets < 36 and np.all(np.isfinite(m.scalar))


def test_plot3d_files_swapped():
    # A Q file holds more than a grid's worth of data; it must not pass as one.
    with pytest.raises(MeshError, match="not a whole-grid binary PLOT3D grid"):
        read_plot3d(BF_Q, BF_Q)
    with pytest.raises(MeshError, match="not a whole-grid binary PLOT3D solution"):
        read_plot3d(BF_XYZ, BF_XYZ)


def test_default_scalar_skips_vectors_and_no_arrays_is_an_error(tmp_path):
    grid = _two_tet_grid()
    grid.point_data["v"] = np.ones((5, 3))
    grid.point_data.active_scalars_name = "v"
    path = tmp_path / "vec.vtu"
    grid.save(path)
    assert read_mesh(path).scalar_name == "s"
    bare = pv.UnstructuredGrid(np.array([4, 0, 1, 2, 3]), np.array([10], np.uint8), np.eye(4, 3))
    path = tmp_path / "bare.vtu"
    bare.save(path)
    with pytest.raises(MeshError, match="no point or cell array"):
        read_mesh(path)


# --------------------------------------------------------------------------
# The default scalar
# --------------------------------------------------------------------------

def _grid_with_arrays(path, point_arrays, active=None, cell_arrays=()):
    grid = pv.ImageData(dimensions=(3, 3, 3)).cast_to_unstructured_grid()
    for name, kind in point_arrays:
        values = np.arange(grid.n_points) if kind == "int" else np.sin(grid.points[:, 0] + 2 * grid.points[:, 1])
        grid.point_data[name] = np.stack([values, 2 * values, values + 1], axis=1) if kind == "vector" else values
    for name, kind in cell_arrays:
        grid.cell_data[name] = np.arange(grid.n_cells) if kind == "int" else np.cos(np.arange(grid.n_cells, dtype=float))
    grid.point_data.active_scalars_name = active   # pyvista makes the first array active otherwise
    grid.save(path)
    return path


@pytest.mark.parametrize("arrays,active,expected", [
    # VTK's can.vtu and AngularSector.vtk put a numbering array first: never the default then
    ([("GlobalNodeId", "int"), ("PointId", "int"), ("DISPL", "float")], None, "DISPL"),
    ([("PointId", "int"), ("ObjectId", "int"), ("pressure", "float")], "PointId", "pressure"),
    ([("element_index", "int"), ("temperature", "float"), ("Velocity Mag", "float")], None, "temperature"),
    # the active scalars win among physical fields; integer fields come after floating ones
    ([("count", "int"), ("a", "float"), ("b", "float")], "b", "b"),
    ([("count", "int"), ("a", "float")], None, "a"),
    # only numbering arrays: one of them rather than nothing
    ([("GlobalNodeId", "int"), ("PointId", "int")], None, "GlobalNodeId"),
    # only vectors (VTK's notch_disp.vtu): the length of the first
    ([("PointId", "int"), ("Nodal Displacement", "vector")], None, "Nodal Displacement:magnitude"),
])
def test_default_scalar_skips_numbering_arrays(tmp_path, arrays, active, expected):
    mesh = read_mesh(_grid_with_arrays(tmp_path / "m.vtu", arrays, active))
    assert mesh.scalar_name == expected
    note = next(n for n in mesh.notes if "chosen by default" in n)
    assert expected in note and "--scalar" in note
    skipped = [name for name, _ in arrays if name != expected and any(k in name.lower() for k in ("id", "index"))]
    if expected.endswith(":magnitude"):
        np.testing.assert_allclose(mesh.scalar, np.sqrt(6 * np.sin(mesh.points[:, 0] + 2 * mesh.points[:, 1]) ** 2
                                                        + 2 * np.sin(mesh.points[:, 0] + 2 * mesh.points[:, 1]) + 1),
                                   rtol=1e-6)
    assert all(name in note for name in skipped), note


def test_default_scalar_prefers_point_fields_to_cell_fields(tmp_path):
    path = _grid_with_arrays(tmp_path / "m.vtu", [("PointId", "int")], cell_arrays=[("stress", "float")])
    mesh = read_mesh(path)
    assert mesh.scalar_name == "stress"     # a physical cell field over a point numbering
