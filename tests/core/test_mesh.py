"""TetMesh assembly (gradients, degeneracy, validation) and the cell splitter."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from bivar.core.errors import BivarError, MeshError
from bivar.core.mesh import (GeometryCache, build_mesh, cell_gradients, degenerate_mask, signed_volumes,
                             vertex_gradients)
from bivar.core.tetrahedralize import (freudenthal_structured, split_hexahedra, split_pyramids,
                                       split_voxels, split_wedges, tet_faces)

UNIT_TET = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)


# --------------------------------------------------------------------------
# Gradients
# --------------------------------------------------------------------------

def _random_tets(rng, m):
    """m independent, well-shaped random tets (4m points), far from the origin."""
    base = rng.uniform(-1, 1, (m, 1, 3)) * 100.0
    pts = base + UNIT_TET[None] + rng.uniform(-0.3, 0.3, (m, 4, 3))
    return pts.reshape(-1, 3), np.arange(4 * m).reshape(m, 4)


def test_cell_gradients_exact_for_linear_field():
    rng = np.random.default_rng(1)
    pts, tets = _random_tets(rng, 500)
    a, b = np.array([0.7, -2.5, 1.25]), 3.0
    s = pts @ a + b
    grad = cell_gradients(pts, tets, s)
    np.testing.assert_allclose(grad, np.broadcast_to(a, grad.shape), rtol=0, atol=1e-9)


def test_vertex_gradient_and_g_exact_for_linear_field_on_shared_mesh():
    # A shared (conforming) mesh: every vertex average of a constant is that constant.
    dims = (4, 3, 5)
    rng = np.random.default_rng(2)
    g = np.stack(np.meshgrid(*[np.arange(d, dtype=float) for d in dims], indexing="ij"), -1)
    pts = g.transpose(2, 1, 0, 3).reshape(-1, 3)  # i fastest
    pts = pts + rng.uniform(-0.2, 0.2, pts.shape)
    a = np.array([1.0, 2.0, -0.5])
    mesh = build_mesh(pts, freudenthal_structured(dims), pts @ a - 7.0, scalar_name="lin")
    np.testing.assert_allclose(mesh.gradient, np.broadcast_to(a, mesh.gradient.shape), atol=1e-10)
    np.testing.assert_allclose(mesh.gmag, np.linalg.norm(a), atol=1e-10)


def _two_tet_mesh():
    """Tets A (V = 1/6, s = x + z) and B (V = 1/3, s = x) sharing face 0-1-2,
    plus a point 5 that no tet uses."""
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -2], [5, 5, 5]], float)
    tets = np.array([[0, 1, 2, 3], [0, 2, 1, 4]])
    s = np.array([0.0, 1.0, 0.0, 1.0, 0.0, 42.0])
    return pts, tets, s


def test_volume_weighted_vertex_gradient_by_hand():
    pts, tets, s = _two_tet_mesh()
    mesh = build_mesh(pts, tets, s, scalar_name="s")
    np.testing.assert_allclose(signed_volumes(pts, mesh.tets), [1 / 6, 1 / 3])
    # Shared vertices: (1/6 (1,0,1) + 1/3 (1,0,0)) / (1/2) = (1, 0, 1/3).
    expect = np.array([[1, 0, 1 / 3], [1, 0, 1 / 3], [1, 0, 1 / 3], [1, 0, 1], [1, 0, 0], [0, 0, 0]])
    np.testing.assert_allclose(mesh.gradient, expect, atol=1e-14)
    np.testing.assert_allclose(mesh.gmag, np.linalg.norm(expect, axis=1), atol=1e-14)
    # An unweighted mean would give (1, 0, 1/2) at the shared vertices.
    assert abs(mesh.gradient[0, 2] - 0.5) > 0.1


def test_vertex_gradients_bincount_matches_loop():
    rng = np.random.default_rng(3)
    n, m = 50, 300
    tets = rng.integers(0, n, (m, 4))
    cg = rng.normal(size=(m, 3))
    vol = rng.uniform(-1, 1, m)
    deg = rng.random(m) < 0.2
    got = vertex_gradients(n, tets, cg, vol, degenerate=deg)
    num, den = np.zeros((n, 3)), np.zeros(n)
    for t in range(m):  # reference implementation, slow on purpose
        if deg[t]:
            continue
        for v in tets[t]:
            num[v] += abs(vol[t]) * cg[t]
            den[v] += abs(vol[t])
    want = np.divide(num, den[:, None], out=np.zeros_like(num), where=den[:, None] > 0)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)


def _same_mesh(a, b):
    for name in ("points", "tets", "scalar", "gradient", "gmag", "degenerate"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), name
    assert a.notes == b.notes


def _step_meshes():
    """A jittered grid with a sliver and half its cells given in negative order, and three fields on it."""
    rng = np.random.default_rng(8)
    dims = (5, 4, 4)
    g = np.stack(np.meshgrid(*[np.arange(d, dtype=float) for d in dims], indexing="ij"), -1)
    pts = g.transpose(2, 1, 0, 3).reshape(-1, 3) + rng.uniform(-0.2, 0.2, (np.prod(dims), 3))
    pts[2, 0] = 0.0
    tets = freudenthal_structured(dims)
    tets[::2] = tets[::2][:, [0, 2, 1, 3]]
    pts = np.vstack([pts, pts[tets[0, :3]].mean(axis=0) + [0, 0, 1e-15]])
    tets = np.vstack([tets, np.append(tets[0, :3], len(pts) - 1)])
    fields = [np.sin(pts @ [1.0, 0.5, -0.3] + t) * (1 + t) for t in (0.0, 0.7, 1.9)]
    return pts, tets, fields


def test_a_step_with_the_last_steps_points_and_cells_reuses_its_geometry_bit_for_bit():
    pts, tets, fields = _step_meshes()
    cache = GeometryCache()
    first = build_mesh(pts, tets, fields[0], scalar_name="f", geometry=cache)
    assert first.n_degenerate == 1 and any("re-oriented" in n for n in first.notes)
    for step, s in enumerate(fields[1:], start=1):
        # Fresh copies, as a reader gives them for every step.
        mesh = build_mesh(pts.copy(), tets.copy(), s, scalar_name="f", geometry=cache)
        assert cache.reused == step
        _same_mesh(mesh, build_mesh(pts, tets, s, scalar_name="f"))
        assert mesh.tets is first.tets and mesh.degenerate is first.degenerate   # shared, read-only
        assert not mesh.tets.flags.writeable and mesh.points is not first.points
    # What the cache kept is its own: changing a mesh's points or the caller's arrays reuses nothing stale.
    mesh.points[0] = 99.0
    pts[1] += 0.01
    nudged = build_mesh(pts, tets, fields[1], scalar_name="f", geometry=cache)
    assert cache.reused == 2
    _same_mesh(nudged, build_mesh(pts, tets, fields[1], scalar_name="f"))
    assert not np.array_equal(nudged.gradient, mesh.gradient)


@pytest.mark.parametrize("change", ["a point moved by one ulp", "a zero coordinate's sign", "two cells swapped",
                                    "a cell's vertices turned", "a cell less"])
def test_a_step_whose_points_or_cells_differ_is_built_afresh(change):
    pts, tets, fields = _step_meshes()
    cache = GeometryCache()
    build_mesh(pts, tets, fields[0], scalar_name="f", geometry=cache)
    pts, tets = pts.copy(), tets.copy()
    if change == "a point moved by one ulp":
        pts[3, 1] = np.nextafter(pts[3, 1], np.inf)
    elif change == "a zero coordinate's sign":
        pts[2, 0] = -0.0                           # == 0.0, but not the same bits
    elif change == "two cells swapped":
        tets[[4, 9]] = tets[[9, 4]]
    elif change == "a cell's vertices turned":
        tets[5] = tets[5, [1, 2, 0, 3]]            # the same orientation, another first vertex
    else:
        tets = tets[:-1]
    mesh = build_mesh(pts, tets, fields[1], scalar_name="f", geometry=cache)
    assert cache.reused == 0
    _same_mesh(mesh, build_mesh(pts, tets, fields[1], scalar_name="f"))
    again = build_mesh(pts, tets, fields[2], scalar_name="f", geometry=cache)   # the changed step is the one kept
    assert cache.reused == 1
    _same_mesh(again, build_mesh(pts, tets, fields[2], scalar_name="f"))


# --------------------------------------------------------------------------
# Degenerate cells
# --------------------------------------------------------------------------

def test_sliver_is_degenerate_and_ignored_by_gradients():
    pts, tets, s = _two_tet_mesh()
    # A sliver on face 0-1-2: apex 1e-14 above the plane, a wild value there.
    pts = np.vstack([pts, [0.3, 0.3, 1e-14]])
    s = np.append(s, 1e6)
    tets = np.vstack([tets, [0, 1, 2, 6]])
    mesh = build_mesh(pts, tets, s, scalar_name="s")
    assert mesh.degenerate.tolist() == [False, False, True]
    assert mesh.n_degenerate == 1
    assert any("1 of 3 tetrahedra are degenerate" in n for n in mesh.notes)
    np.testing.assert_allclose(mesh.gradient[0], [1, 0, 1 / 3], atol=1e-12)
    assert np.all(mesh.gradient[6] == 0)  # only a degenerate cell: no gradient


def test_degenerate_threshold_is_relative_to_bbox_diagonal():
    # Scale a tet so that |V| is just below / above 1e-12 L^3.
    far = np.array([[0, 0, 0], [10, 10, 10]], float)  # fixes L = 10 sqrt(3)
    L3 = (10 * np.sqrt(3)) ** 3
    for factor, expect in ((0.9, True), (1.1, False)):
        h = factor * 1e-12 * L3 * 6  # unit right tet with height h has V = h / 6
        pts = np.vstack([far, UNIT_TET[:3], [0, 0, h]])
        mask = degenerate_mask(pts, np.array([[2, 3, 4, 5]]))
        assert mask.tolist() == [expect]


def test_negative_tets_are_reoriented():
    pts, tets, s = _two_tet_mesh()
    flipped = tets[:, [0, 2, 1, 3]]
    mesh = build_mesh(pts, flipped, s, scalar_name="s")
    assert np.all(signed_volumes(mesh.points, mesh.tets) > 0)
    assert any("re-oriented 2" in n for n in mesh.notes)


def test_reoriented_cells_gradients_are_those_of_the_cells_given_in_that_orientation():
    """The edges are computed once, and swapped for the re-oriented cells: the gradients and vertex weights
    come out bit for bit as from cells given positively oriented."""
    rng = np.random.default_rng(1)
    pts = rng.random((300, 3))
    tets = np.array([rng.choice(300, 4, replace=False) for _ in range(2000)])
    s = np.sin(4 * pts[:, 0]) + pts[:, 1] * pts[:, 2]
    mixed = build_mesh(pts, tets, s, scalar_name="s")
    assert any("re-oriented" in n for n in mixed.notes)
    positive = build_mesh(pts, mixed.tets, s, scalar_name="s")
    assert not any("re-oriented" in n for n in positive.notes)
    for name in ("tets", "gradient", "gmag", "degenerate"):
        a, b = np.asarray(getattr(mixed, name)), np.asarray(getattr(positive, name))
        assert a.tobytes() == b.tobytes(), name


# --------------------------------------------------------------------------
# build_mesh validation
# --------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, message", [
    (dict(points=np.zeros((6, 2))), "points must have shape"),
    (dict(tets=np.zeros((2, 3), int)), "tets must have shape"),
    (dict(tets=np.array([[0, 1, 2, 9], [0, 2, 1, 4]])), "outside 0..5"),
    (dict(tets=np.array([[0, 1, 2, -1], [0, 2, 1, 4]])), "outside 0..5"),
    (dict(tets=np.array([[0, 1, 2, 3.5], [0, 2, 1, 4]])), "integer point indices"),
    (dict(scalar=np.zeros(5)), "must have shape (6,)"),
    (dict(scalar=np.array(["a"] * 6)), "must be numeric"),
    (dict(tets=np.zeros((0, 4), int)), "empty mesh"),
    (dict(gmag=np.zeros(3)), "gradient-magnitude array"),
])
def test_build_mesh_rejects_bad_arrays(kwargs, message):
    pts, tets, s = _two_tet_mesh()
    args = dict(points=pts, tets=tets, scalar=s)
    args.update(kwargs)
    with pytest.raises(MeshError, match=message.replace("(", r"\(").replace(")", r"\)")):
        build_mesh(args["points"], args["tets"], args["scalar"], scalar_name="s",
                   gmag=kwargs.get("gmag"), source="file.vtu")


def test_errors_name_the_source_file():
    pts, tets, s = _two_tet_mesh()
    with pytest.raises(MeshError, match=r"^some/file\.vtu: "):
        build_mesh(pts, tets[:, :3], s, scalar_name="s", source="some/file.vtu")
    assert issubclass(MeshError, BivarError)


def test_nonfinite_scalar_is_an_error_naming_array_and_count():
    pts, tets, s = _two_tet_mesh()
    s = s.copy()
    s[[1, 3]] = [np.nan, np.inf]
    with pytest.raises(MeshError, match=r"scalar array 'Temp' has 2 non-finite"):
        build_mesh(pts, tets, s, scalar_name="Temp")
    p = pts.copy()
    p[4, 0] = np.nan
    with pytest.raises(MeshError, match=r"point coordinates has 1 non-finite"):
        build_mesh(p, tets, _two_tet_mesh()[2], scalar_name="Temp")


def test_drop_nonfinite_drops_touching_cells_and_unused_points():
    pts, tets, s = _two_tet_mesh()
    s = s.copy()
    s[3] = np.nan  # only tet A uses point 3
    mesh = build_mesh(pts, tets, s, scalar_name="s", drop_nonfinite=True)
    assert mesh.n_tets == 1
    assert mesh.n_points == 4  # points 0, 1, 2, 4 remain (3 had NaN, 5 was unused)
    assert np.all(np.isfinite(mesh.scalar))
    np.testing.assert_allclose(mesh.gradient, np.tile([1.0, 0, 0], (4, 1)), atol=1e-14)
    assert any("dropped 1 tetrahedra" in n for n in mesh.notes)
    s[:] = np.nan
    with pytest.raises(MeshError, match="empty mesh"):
        build_mesh(pts, tets, s, scalar_name="s", drop_nonfinite=True)


def test_named_gmag_replaces_gradient_magnitude():
    pts, tets, s = _two_tet_mesh()
    g = np.arange(6, dtype=float)
    mesh = build_mesh(pts, tets, s, scalar_name="s", gmag=g, gmag_name="G")
    np.testing.assert_array_equal(mesh.gmag, g)
    np.testing.assert_allclose(mesh.gradient[3], [1, 0, 1])  # gradients still computed
    assert any("'G'" in n for n in mesh.notes)


def test_build_mesh_does_not_alias_inputs():
    pts, tets, s = _two_tet_mesh()
    mesh = build_mesh(pts, tets, s, scalar_name="s")
    mesh.points[0] = 99.0
    assert pts[0, 0] == 0.0


# --------------------------------------------------------------------------
# Splitting cells into tetrahedra
# --------------------------------------------------------------------------

HEX_CORNERS = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                        [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
WEDGE_CORNERS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1]], float)
PYRAMID_CORNERS = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.4, 0.6, 1]], float)


def _every_labelling(corners):
    """One cell per permutation of global labels, each with its own points.

    Cell c lists the indices base_c + perm[k]; the point with that index sits
    at corner k, so the cell's geometry is always the same but the order of
    its global indices goes through every case.
    """
    k = len(corners)
    perms = np.array(list(itertools.permutations(range(k))))
    cells = perms + k * np.arange(len(perms))[:, None]
    pts = np.empty((cells.size, 3))
    pts[cells.ravel()] = np.tile(corners, (len(perms), 1))
    return cells, pts


@pytest.mark.parametrize("split, corners, volume, per_cell", [
    (lambda c, p: split_hexahedra(c, p, 6), HEX_CORNERS, 1.0, {6}),
    (lambda c, p: split_hexahedra(c, p, 5), HEX_CORNERS, 1.0, {5, 6}),
    (split_wedges, WEDGE_CORNERS, 0.5, {3}),
    (split_pyramids, PYRAMID_CORNERS, 1 / 3, {2}),
])
def test_split_every_vertex_labelling(split, corners, volume, per_cell):
    cells, pts = _every_labelling(corners)
    tets, parent = split(cells, pts)
    vol = signed_volumes(pts, tets)
    assert np.all(vol > 1e-3)  # positive and not flat
    np.testing.assert_allclose(np.bincount(parent, weights=vol), volume, rtol=1e-12)
    assert set(np.bincount(parent).tolist()) == per_cell
    # Every tet uses only its own cell's vertices.
    assert np.all(tets // len(corners) == parent[:, None])


def test_voxel_order_is_converted():
    vox = np.array([[0, 1, 3, 2, 4, 5, 7, 6]])  # voxel order of HEX_CORNERS' points
    tets, _ = split_voxels(vox, HEX_CORNERS)
    assert np.isclose(signed_volumes(HEX_CORNERS, tets).sum(), 1.0)
    assert np.all(signed_volumes(HEX_CORNERS, tets) > 0)


def _mixed_box_mesh(seed=4, n=(4, 3, 3)):
    """A box of hexes, one column of wedge pairs, one cell as 6 pyramids.

    Interior points are perturbed (so quad faces are not planar and a
    non-conforming split would change the total volume) and point labels
    are shuffled (so the smallest index of a face is anywhere).
    Returns points, {kind: cells}, box volume, number of boundary quads.
    """
    rng = np.random.default_rng(seed)
    nx, ny, nz = n
    grid = np.stack(np.meshgrid(np.arange(nx + 1.0), np.arange(ny + 1.0), np.arange(nz + 1.0),
                                indexing="ij"), -1).reshape(-1, 3)
    inside = np.all((grid > 0) & (grid < np.array(n)), axis=1)
    grid[inside] += rng.uniform(-0.2, 0.2, (inside.sum(), 3))
    pid = lambda i, j, k: (i * (ny + 1) + j) * (nz + 1) + k  # noqa: E731
    hexes, wedges, pyramids = [], [], []
    pts = list(grid)
    for i, j, k in itertools.product(range(nx), range(ny), range(nz)):
        h = [pid(i, j, k), pid(i + 1, j, k), pid(i + 1, j + 1, k), pid(i, j + 1, k),
             pid(i, j, k + 1), pid(i + 1, j, k + 1), pid(i + 1, j + 1, k + 1), pid(i, j + 1, k + 1)]
        if (i, j) == (1, 1):  # a column of wedge pairs cut along the plane 0-2-6-4
            wedges += [[h[0], h[1], h[2], h[4], h[5], h[6]], [h[0], h[2], h[3], h[4], h[6], h[7]]]
        elif (i, j, k) == (2, 1, 1):  # 6 pyramids around a (perturbed) centre
            c = len(pts)
            pts.append(grid[h].mean(axis=0) + rng.uniform(-0.1, 0.1, 3))
            for f in ([0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]):
                pyramids.append([h[f[0]], h[f[1]], h[f[2]], h[f[3]], c])
        else:
            hexes.append(h)
    pts = np.array(pts)
    shuffle = rng.permutation(len(pts))  # old index -> new index
    new_pts = np.empty_like(pts)
    new_pts[shuffle] = pts
    cells = {"hex": shuffle[np.array(hexes)], "wedge": shuffle[np.array(wedges)],
             "pyramid": shuffle[np.array(pyramids)]}
    boundary_quads = 2 * (nx * ny + ny * nz + nz * nx)
    return new_pts, cells, float(nx * ny * nz), boundary_quads


def _split_mixed(pts, cells, hex_tets=6):
    parts = [split_hexahedra(cells["hex"], pts, hex_tets)[0], split_wedges(cells["wedge"], pts)[0],
             split_pyramids(cells["pyramid"], pts)[0]]
    return np.concatenate(parts)


@pytest.mark.parametrize("hex_tets", [6, 5])
def test_mixed_mesh_split_is_conforming_and_preserves_volume(hex_tets):
    pts, cells, box_volume, boundary_quads = _mixed_box_mesh()
    tets = _split_mixed(pts, cells, hex_tets)
    vol = signed_volumes(pts, tets)
    assert np.all(vol > 0)
    assert np.isclose(vol.sum(), box_volume, rtol=1e-12)
    faces, counts = tet_faces(tets)
    assert counts.max() == 2
    # Each boundary quad gives exactly 2 boundary triangles; a quad cut two
    # ways inside the mesh would add 4 unmatched triangles.
    assert np.count_nonzero(counts == 1) == 2 * boundary_quads


def test_conformity_check_catches_a_non_conforming_split():
    # The same mesh with every hexahedron cut by a fixed local pattern (the
    # Freudenthal tets of its own vertex 0): neighbours disagree on faces.
    pts, cells, box_volume, boundary_quads = _mixed_box_mesh()
    h = cells["hex"]
    local = [[0, 1, 2, 6], [0, 2, 3, 6], [0, 3, 7, 6], [0, 7, 4, 6], [0, 4, 5, 6], [0, 5, 1, 6]]
    naive = np.concatenate([h[:, local].reshape(-1, 4), split_wedges(cells["wedge"], pts)[0],
                            split_pyramids(cells["pyramid"], pts)[0]])
    _, counts = tet_faces(naive)
    assert np.count_nonzero(counts == 1) > 2 * boundary_quads


def test_freudenthal_structured_layout():
    dims = (3, 4, 5)
    tets = freudenthal_structured(dims)
    assert tets.shape == (6 * 2 * 3 * 4, 4)
    # Cell 0: c000 = 0, e = (1, 3, 12), c111 = 16; axis pairs xy, xz, yx, yz, zx, zy.
    want = [[0, 1, 4, 16], [0, 13, 1, 16], [0, 4, 3, 16], [0, 3, 15, 16], [0, 12, 13, 16], [0, 15, 12, 16]]
    assert tets[:6].tolist() == want
    # Cell 1 (i fastest) is cell 0 shifted by one point.
    assert (tets[6:12] - tets[:6]).tolist() == [[1] * 4] * 6
    grid = np.stack(np.meshgrid(*[np.arange(d, dtype=float) for d in dims], indexing="ij"), -1)
    pts = grid.transpose(2, 1, 0, 3).reshape(-1, 3)
    vol = signed_volumes(pts, tets)
    assert np.allclose(vol, 1 / 6)
    _, counts = tet_faces(tets)
    assert counts.max() == 2
    assert np.count_nonzero(counts == 1) == 2 * 2 * (2 * 3 + 3 * 4 + 4 * 2)
    # A mirrored (left-handed) grid is re-oriented when the points are given.
    mirrored = pts * [-1, 1, 1]
    assert np.all(signed_volumes(mirrored, freudenthal_structured(dims, mirrored)) > 0)
    with pytest.raises(MeshError, match="no 3D cell"):
        freudenthal_structured((1, 4, 5))
