"""Exact ray / tetrahedron segments (spec section 4) and linear fields in cells."""
import itertools

import numpy as np
import pytest

from bivar.core.camera import Camera
from bivar.core.mesh import TetMesh
from bivar.core.raycast import (RaySegments, TetInterpolator, point_fields, trace_camera,
                                trace_segments)
from support import LOX



# ----------------------------------------------------------------- helpers
def make_mesh(points, tets, degenerate=None, scalar=None):
    points = np.asarray(points, dtype=np.float64)
    tets = np.asarray(tets, dtype=np.int64)
    n = len(points)
    if degenerate is None:
        degenerate = np.zeros(len(tets), dtype=bool)
    if scalar is None:
        scalar = np.zeros(n)
    return TetMesh(points=points, tets=tets, scalar=scalar, scalar_name="s",
                   gradient=np.zeros((n, 3)), gmag=np.zeros(n), degenerate=np.asarray(degenerate))


def kuhn_grid(n, size=1.0):
    """[0, size]^3 in n^3 cubes, each split into the 6 Kuhn tets around its main
    diagonal; every cube face is cut along its diagonal from the lowest corner,
    so the mesh is conforming. Internal faces lie in the planes x, y or z =
    k size / n and x - y, y - z or x - z = k size / n."""
    ticks = np.linspace(0.0, size, n + 1)
    points = np.array(list(itertools.product(ticks, ticks, ticks)))
    index = lambda i, j, k: (i * (n + 1) + j) * (n + 1) + k
    tets = []
    for corner in itertools.product(range(n), repeat=3):
        for perm in itertools.permutations(range(3)):
            walk = [list(corner)]
            for axis in perm:
                step = list(walk[-1])
                step[axis] += 1
                walk.append(step)
            tets.append([index(*v) for v in walk])
    return points, np.array(tets)


def five_tet_cube():
    """The unit cube as one central tet and four corner tets."""
    points = np.array(list(itertools.product([0.0, 1.0], repeat=3)))   # index = 4x + 2y + z
    tets = [[0, 3, 5, 6], [1, 0, 3, 5], [2, 0, 3, 6], [4, 0, 5, 6], [7, 3, 5, 6]]
    return points, np.array(tets)


def box_chord(o, d, lo, hi):
    """Length of {l >= 0 : o + l d in the box}, by the slab method (not by tets)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (lo - o) / d
        tb = (hi - o) / d
    ta = np.where(d == 0, np.where(o >= lo, -np.inf, np.inf), ta)
    tb = np.where(d == 0, np.where(o <= hi, np.inf, -np.inf), tb)
    near = np.maximum(np.max(np.minimum(ta, tb), axis=1), 0.0)
    far = np.min(np.maximum(ta, tb), axis=1)
    return np.maximum(far - near, 0.0), near, far


def per_ray_checks(seg: RaySegments, chord, near, far, tol=1e-12):
    """Each ray's segments: total = chord, first starts at the entry, last ends at
    the exit, consecutive segments meet (no gap, no overlap)."""
    total = np.bincount(seg.ray, seg.length, minlength=seg.n_rays)
    scale = np.maximum(np.abs(far), 1.0)
    np.testing.assert_allclose(total, chord, rtol=0, atol=tol * 4 * scale.max())
    off = seg.offsets()
    for r in range(seg.n_rays):
        a, b = off[r], off[r + 1]
        if chord[r] == 0:
            assert b - a == 0 or np.sum(seg.length[a:b]) <= tol
            continue
        assert b > a, f"ray {r}: no segment"
        assert abs(seg.l_in[a] - near[r]) <= tol * scale[r]
        assert abs(seg.l_out[b - 1] - far[r]) <= tol * scale[r]
        gaps = seg.l_in[a + 1:b] - seg.l_out[a:b - 1]
        assert np.all(np.abs(gaps) <= tol * scale[r]), f"ray {r}: gap/overlap {np.abs(gaps).max()}"


def assert_sorted(seg: RaySegments):
    assert np.all(np.diff(seg.ray) >= 0)
    same = seg.ray[1:] == seg.ray[:-1]
    assert np.all(seg.l_in[1:][same] >= seg.l_in[:-1][same])
    assert np.all(seg.l_out > seg.l_in) and np.all(seg.l_in >= 0)


def assert_same_segments(a: RaySegments, b: RaySegments):
    assert a.n_rays == b.n_rays and len(a) == len(b)
    for name in ("ray", "tet", "l_in", "l_out"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# ----------------------------------------------------------------- one tet
def reference_interval(points, o, d):
    """[l_in, l_out] of a ray in one tet from barycentric coordinates alone: the
    smallest barycentric coordinate is concave along the ray; find its maximum
    by sampling and golden-section search, then its two roots by bisection."""
    m = np.column_stack([points[1] - points[0], points[2] - points[0], points[3] - points[0]])
    inv = np.linalg.inv(m)

    def phi(l):
        b = inv @ (o + l * d - points[0])
        return min(1.0 - b.sum(), *b)

    ls = np.linspace(0.0, 20.0, 4001)
    bary = (ls[:, None] * d + (o - points[0])) @ inv.T
    vals = np.minimum(1.0 - bary.sum(axis=1), bary.min(axis=1))
    k = int(np.argmax(vals))
    if vals[k] <= 0:
        return None
    a, b = ls[max(k - 1, 0)], ls[min(k + 1, len(ls) - 1)]
    for _ in range(60):
        c1, c2 = a + 0.382 * (b - a), b - 0.382 * (b - a)
        a, b = (a, c2) if phi(c1) > phi(c2) else (c1, b)
    top = (a + b) / 2

    def root(lo, hi):          # phi(lo) and phi(hi) of opposite signs
        for _ in range(80):
            mid = (lo + hi) / 2
            if (phi(mid) >= 0) == (phi(lo) >= 0):
                lo = mid
            else:
                hi = mid
        return (lo + hi) / 2

    l_in = 0.0 if phi(0.0) >= 0 else root(0.0, top)
    return l_in, root(top, 20.0)


def test_single_tet_against_barycentric_reference():
    rng = np.random.default_rng(1)
    points = np.array([[0.1, 0.2, 0.0], [1.3, 0.1, 0.2], [0.4, 1.1, 0.1], [0.5, 0.4, 1.2]])
    mesh = make_mesh(points, [[0, 1, 2, 3]])
    centroid = points.mean(axis=0)
    # Rays from outside aimed near the tet (some miss), and rays from inside it.
    origins = np.concatenate([centroid + unit(rng.normal(size=(40, 3))) * 3.0,
                              centroid + rng.uniform(-0.08, 0.08, (10, 3))])
    aims = centroid + rng.normal(scale=0.35, size=(50, 3))
    directions = unit(aims - origins)
    seg = trace_segments(mesh, origins, directions)
    assert_sorted(seg)
    hits = 0
    for r in range(50):
        ref = reference_interval(points, origins[r], directions[r])
        mine = np.flatnonzero(seg.ray == r)
        if ref is None or ref[1] - ref[0] < 1e-9:
            assert len(mine) == 0 or seg.length[mine].sum() < 1e-9
            continue
        hits += 1
        assert len(mine) == 1
        assert seg.tet[mine[0]] == 0
        np.testing.assert_allclose([seg.l_in[mine[0]], seg.l_out[mine[0]]], ref, rtol=0, atol=1e-12)
    assert hits >= 30
    assert np.all(seg.l_in[np.isin(seg.ray, np.arange(40, 50))] == 0.0)


def test_single_tet_misses_and_behind():
    mesh = make_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1, 2, 3]])
    origins = np.array([[0.2, 0.2, -1.0], [0.2, 0.2, 2.0], [2.0, 2.0, -1.0], [0.2, 0.2, 0.2]])
    directions = np.array([[0, 0, -1.0], [0, 0, 1.0], [0, 0, 1.0], [0, 0, 1.0]])
    seg = trace_segments(mesh, origins, directions)
    # Only the ray starting inside hits: from 0 to the face x + y + z = 1.
    assert seg.ray.tolist() == [3]
    np.testing.assert_allclose([seg.l_in[0], seg.l_out[0]], [0.0, 0.4], rtol=0, atol=1e-15)


def test_vertex_order_does_not_matter():
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    o = np.array([[0.1, 0.2, -1.0]])
    d = unit([[0.1, 0.05, 1.0]])
    first = trace_segments(make_mesh(points, [[0, 1, 2, 3]]), o, d)
    for perm in itertools.permutations(range(4)):
        other = trace_segments(make_mesh(points, [list(perm)]), o, d)
        np.testing.assert_array_equal(other.l_in, first.l_in)
        np.testing.assert_array_equal(other.l_out, first.l_out)


# ----------------------------------------------------------------- cubes
@pytest.mark.parametrize("build", [five_tet_cube, lambda: kuhn_grid(1), lambda: kuhn_grid(4, size=2.0)],
                         ids=["5-tet cube", "6-tet cube", "4x4x4 grid of 6-tet cubes"])
def test_random_rays_tile_the_cube_chord(build):
    points, tets = build()
    mesh = make_mesh(points, tets)
    lo, hi = points.min(axis=0), points.max(axis=0)
    rng = np.random.default_rng(7)
    n = 300
    origins = rng.uniform(lo - 1.5 * (hi - lo), hi + 1.5 * (hi - lo), (n, 3))
    targets = rng.uniform(lo, hi, (n, 3))
    directions = unit(targets - origins)
    seg = trace_segments(mesh, origins, directions, chunk=5000)
    assert_sorted(seg)
    chord, near, far = box_chord(origins, directions, lo, hi)
    assert np.all(chord > 0)
    per_ray_checks(seg, chord, near, far)


def _grid_rays():
    """Rays through a 4x4x4 Kuhn grid of the unit cube that hit its shared
    vertices, edges and face planes exactly (all coordinates below are exact
    in binary)."""
    g = [0.25, 0.5, 0.75]
    rays = []
    for axis in range(3):
        a, b = (axis + 1) % 3, (axis + 2) % 3
        for u, v, kind in [(g[0], g[1], "along an edge"), (g[1], g[1], "along an edge"),
                           (0.25, 0.375, "in an axis face plane"), (0.375, 0.25, "in an axis face plane"),
                           (0.375, 0.375, "in a diagonal face plane"), (0.625, 0.375, "in a diagonal face plane"),
                           (0.3, 0.55, "generic")]:
            for sign in (1.0, -1.0):
                o = np.zeros(3)
                d = np.zeros(3)
                d[axis] = sign
                o[axis] = -0.5 if sign > 0 else 1.5
                o[a], o[b] = u, v
                rays.append((o, d, kind))
    # Along the main diagonals of the cubes (the edges all six Kuhn tets share).
    for shift in [(0.0, 0.0), (0.25, 0.0), (0.5, 0.25)]:
        o = np.array([shift[0] - 1.0, shift[1] - 1.0, -1.0])
        rays.append((o, unit([1.0, 1.0, 1.0]), "along a diagonal edge"))
        rays.append((o + [2.5, 2.5, 2.5], unit([-1.0, -1.0, -1.0]), "along a diagonal edge"))
    # Through a vertex, and through the middle of an edge, at odd angles.
    for point in ([0.5, 0.5, 0.5], [0.25, 0.75, 0.5], [0.5, 0.5, 0.375], [0.25, 0.375, 0.5]):
        for d in ([0.3, 0.5, 0.81], [-0.7, 0.2, 0.1], [0.0, 0.6, -0.8]):
            d = unit(d)
            rays.append((np.array(point) - 3.0 * d, d, "through a vertex or edge"))
    # In a diagonal face plane x = y, but not along an axis.
    rays.append((np.array([-0.5, -0.5, 0.1]), unit([1.0, 1.0, 0.5]), "in a diagonal face plane"))
    return rays


def test_rays_through_shared_vertices_edges_and_face_planes():
    points, tets = kuhn_grid(4)
    mesh = make_mesh(points, tets)
    rays = _grid_rays()
    origins = np.array([r[0] for r in rays])
    directions = np.array([r[1] for r in rays])
    seg = trace_segments(mesh, origins, directions)
    chord, near, far = box_chord(origins, directions, np.zeros(3), np.ones(3))
    assert np.all(chord > 0.5)
    total = np.bincount(seg.ray, seg.length, minlength=len(rays))
    for r, (_, _, kind) in enumerate(rays):
        assert abs(total[r] - chord[r]) <= 1e-12, f"ray {r} {kind}: {total[r]} != {chord[r]}"
    per_ray_checks(seg, chord, near, far)


def test_ray_in_a_face_plane_is_claimed_by_exactly_one_cell():
    # Two tets sharing the face z = 0 (the triangle 0, 1, 2); a ray lies in it.
    points = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [0.5, 0.5, 1], [0.5, 0.5, -1.0]])
    o = np.array([[-1.0, 0.5, 0.0]])
    d = np.array([[1.0, 0.0, 0.0]])
    for tets in ([[0, 1, 2, 3], [0, 1, 2, 4]], [[4, 2, 1, 0], [3, 0, 2, 1]]):
        seg = trace_segments(make_mesh(points, tets), o, d)
        assert len(seg) == 1
        np.testing.assert_allclose([seg.l_in[0], seg.l_out[0]], [1.0, 2.5], rtol=0, atol=1e-15)


def test_camera_inside_the_mesh_gives_the_chord_from_the_camera():
    points, tets = kuhn_grid(3)
    mesh = make_mesh(points, tets)
    rng = np.random.default_rng(3)
    origins = rng.uniform(0.05, 0.95, (200, 3))
    origins[:4] = [[1 / 3, 1 / 3, 1 / 3], [0.5, 0.5, 0.5], [1 / 3, 0.5, 0.2], [0.5, 0.25, 0.25]]
    directions = unit(rng.normal(size=(200, 3)))
    seg = trace_segments(mesh, origins, directions)
    chord, near, far = box_chord(origins, directions, np.zeros(3), np.ones(3))
    assert np.all(near == 0)
    per_ray_checks(seg, chord, near, far)
    first = seg.offsets()[:-1]
    assert np.all(seg.l_in[first] == 0.0)


def test_degenerate_cells_are_ignored():
    points, tets = kuhn_grid(2)
    extra = np.array([[0.3, 0.3, 0.3], [0.7, 0.3, 0.3], [0.3, 0.7, 0.3], [0.5, 0.5, 0.3]])
    flat = len(points) + np.arange(4)                       # four coplanar points
    all_points = np.concatenate([points, extra])
    duplicate = tets[5]                                     # a real tet, flagged degenerate
    all_tets = np.concatenate([tets, [flat, duplicate]])
    flags = np.zeros(len(all_tets), dtype=bool)
    flags[-1] = True
    mesh = make_mesh(all_points, all_tets, degenerate=flags)
    rng = np.random.default_rng(5)
    origins = rng.uniform(-1, 2, (200, 3))
    directions = unit(rng.uniform(0.2, 0.8, (200, 3)) - origins)
    seg = trace_segments(mesh, origins, directions)
    assert not np.isin(seg.tet, [len(tets), len(tets) + 1]).any()
    per_ray_checks(seg, *box_chord(origins, directions, np.zeros(3), np.ones(3)))
    # The same holds through the camera path.
    cam = Camera(position=[2.5, -1.5, 2.0], target=[0.4, 0.4, 0.35], up=[0, 0, 1], fov_y=40.0,
                 width=24, height=20)
    seg = trace_camera(mesh, cam)
    assert len(seg) > 0 and not np.isin(seg.tet, [len(tets), len(tets) + 1]).any()


def test_offsets_and_empty_rays():
    mesh = make_mesh(*kuhn_grid(1))
    origins = np.array([[0.5, 0.5, -1.0], [5.0, 5.0, -1.0], [0.3, 0.6, 2.0]])
    directions = np.array([[0, 0, 1.0], [0, 0, 1.0], [0, 0, -1.0]])
    seg = trace_segments(mesh, origins, directions)
    off = seg.offsets()
    assert off[0] == 0 and off[-1] == len(seg) and off[1] == off[2]
    assert np.all(seg.ray[off[0]:off[1]] == 0) and np.all(seg.ray[off[2]:off[3]] == 2)
    empty = trace_segments(mesh, np.zeros((0, 3)), np.zeros((0, 3)))
    assert len(empty) == 0 and empty.n_rays == 0


# ----------------------------------------------------------------- camera path
@pytest.fixture(scope="module")
def lox():
    import pyvista as pv

    grid = pv.read(str(LOX))
    return make_mesh(grid.points, grid.cells_dict[10], scalar=np.asarray(grid.point_data["Pressure"]))


@pytest.mark.parametrize("view", [
    dict(position=[6.0, -7.0, 5.0], target=[0.0, 0.0, 0.5], fov_y=40.0),          # outside
    dict(position=[1.5, 0.2, 0.5], target=[-1.0, 1.0, 0.3], fov_y=100.0),         # inside
    dict(position=[6.0, -7.0, 5.0], target=[0.0, 0.0, 0.5], ortho_height=7.0),    # outside, ortho
    dict(position=[1.5, 0.2, 0.5], target=[-1.0, 1.0, 0.3], ortho_height=3.0),    # inside, ortho
], ids=["outside", "inside", "outside-ortho", "inside-ortho"])
def test_trace_camera_equals_trace_segments_on_lox(lox, view):
    cam = Camera(up=[0.0, 0.0, 1.0], width=48, height=48, **view)
    fast = trace_camera(lox, cam)
    slow = trace_segments(lox, *cam.rays())
    assert len(fast) > 5000
    assert_same_segments(fast, slow)
    assert_sorted(fast)
    if "inside" in str(view) and not cam.is_ortho:
        # The eye is in a cell: every ray starts inside the mesh.
        first = fast.offsets()[:-1]
        assert np.all(np.diff(fast.offsets()) > 0) and np.all(fast.l_in[first] == 0.0)


def test_trace_camera_chunking_does_not_change_the_result(lox):
    cam = Camera(position=[1.5, 0.2, 0.5], target=[-1.0, 1.0, 0.3], up=[0, 0, 1], fov_y=100.0,
                 width=32, height=24)
    assert_same_segments(trace_camera(lox, cam), trace_camera(lox, cam, chunk=997))


@pytest.mark.parametrize("position, fov", [
    ([0.5, 0.5, 0.5], 90.0),        # exactly on a vertex shared by many cells
    ([0.5, 0.5, 0.25], 60.0),       # on an edge
    ([0.4, 0.45, 0.5], 150.0),      # in a face plane, very wide view
    ([0.37, 0.61, 0.2], 2.0),       # very narrow view
])
def test_camera_on_shared_features_inside_a_grid(position, fov):
    mesh = make_mesh(*kuhn_grid(4))
    cam = Camera(position=position, target=[0.9, 0.1, 0.8], up=[0, 0, 1], fov_y=fov, width=20, height=16)
    fast = trace_camera(mesh, cam)
    origins, directions = cam.rays()
    assert_same_segments(fast, trace_segments(mesh, origins, directions))
    per_ray_checks(fast, *box_chord(origins, directions, np.zeros(3), np.ones(3)))


def test_orthographic_camera_through_grid_planes():
    # Ortho rays along -z whose origins sit on grid lines and diagonal planes.
    mesh = make_mesh(*kuhn_grid(4))
    cam = Camera(position=[0.5, 0.5, 3.0], target=[0.5, 0.5, 0.0], up=[0, 1, 0], ortho_height=1.0,
                 width=8, height=8)
    origins, directions = cam.rays()
    assert set(np.round(origins[:, 0] * 16).astype(int)) == {1, 3, 5, 7, 9, 11, 13, 15}
    fast = trace_camera(mesh, cam)
    assert_same_segments(fast, trace_segments(mesh, origins, directions))
    per_ray_checks(fast, *box_chord(origins, directions, np.zeros(3), np.ones(3)))


# ----------------------------------------------------------------- fields in cells
def test_point_fields_reproduce_linear_fields(lox):
    rng = np.random.default_rng(11)
    points = lox.points
    a, b = np.array([0.7, -1.3, 2.1]), 0.4
    c, e = np.array([-0.2, 0.5, 0.9]), 3.0
    grad_matrix = rng.normal(size=(3, 3))
    mesh = TetMesh(points=points, tets=lox.tets, scalar=points @ a + b, scalar_name="lin",
                   gradient=points @ grad_matrix.T + 1.0, gmag=points @ c + e,
                   degenerate=lox.degenerate)
    tet = rng.integers(0, mesh.n_tets, 2000)
    w = rng.dirichlet(np.ones(4), 2000)
    x = np.einsum("ki,kic->kc", w, points[mesh.tets[tet]])
    s, g, grad = point_fields(mesh, tet, x)
    np.testing.assert_allclose(s, x @ a + b, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(g, x @ c + e, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(grad, x @ grad_matrix.T + 1.0, rtol=1e-12, atol=1e-12)
    # The barycentric coordinates themselves are recovered.
    np.testing.assert_allclose(TetInterpolator(mesh).barycentric(tet, x), w, rtol=0, atol=1e-10)


def test_point_fields_take_each_cell_s_own_values():
    # Two cells sharing a face, with a field that is linear in each but not overall.
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -1.0]])
    scalar = np.array([0.0, 1.0, 2.0, 3.0, 10.0])
    mesh = make_mesh(points, [[0, 1, 2, 3], [0, 2, 1, 4]], scalar=scalar)
    x = np.array([[0.1, 0.1, 0.1], [0.1, 0.1, -0.1], [0.2, 0.3, 0.0], [0.2, 0.3, 0.0]])
    s, _, _ = point_fields(mesh, [0, 1, 0, 1], x)
    np.testing.assert_allclose(s, [0.1 + 0.2 + 0.3, 0.1 + 0.2 + 1.0, 0.8, 0.8], rtol=0, atol=1e-14)


def test_point_fields_cache_is_per_mesh():
    from bivar.core import raycast
    mesh = make_mesh(*kuhn_grid(1), scalar=np.arange(8.0))
    point_fields(mesh, [0], [[0.1, 0.1, 0.1]])
    cached = raycast._interpolator_for(mesh)
    assert raycast._interpolator_for(mesh) is cached
    mesh.points = mesh.points * 2.0                 # replaced arrays invalidate it
    assert raycast._interpolator_for(mesh) is not cached
    s_before, _, _ = point_fields(mesh, [0], [[0.2, 0.2, 0.2]])
    mesh.scalar = mesh.scalar + 1.0                 # so does a new field
    s_after, _, _ = point_fields(mesh, [0], [[0.2, 0.2, 0.2]])
    np.testing.assert_allclose(s_after, s_before + 1.0, rtol=0, atol=1e-14)


def test_point_fields_of_a_degenerate_cell_are_nan():
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 1.0]])
    mesh = make_mesh(points, [[0, 1, 2, 3], [0, 1, 2, 4]], scalar=np.arange(5.0))
    s, g, grad = point_fields(mesh, [0, 1], [[0.2, 0.2, 0.0], [0.2, 0.2, 0.2]])
    assert np.isnan(s[0]) and np.isnan(grad[0]).all()
    np.testing.assert_allclose(s[1], 0.2 + 0.4 + 0.8, rtol=0, atol=1e-14)


def test_tiny_cells_right_in_front_of_the_eye_are_found():
    # A big tet sets the mesh scale (about 3); a second tet, 1e-7 across, sits
    # 3e-7 in front of the eye: nearer than any near plane a projection could
    # use, so only the "close to the eye" fallback finds it.
    big = np.array([[-1.0, -1.0, 1.0], [1.0, -1.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 2.0]])
    tiny = np.array([[0.0, 0.0, 2e-7], [1e-7, 0.0, 3e-7], [0.0, 1e-7, 3e-7], [-0.5e-7, -0.5e-7, 4e-7]])
    mesh = make_mesh(np.concatenate([big, tiny]), [[0, 1, 2, 3], [4, 5, 6, 7]])
    cam = Camera(position=[0.0, 0.0, 0.0], target=[0.0, 0.0, 1.0], up=[0, 1, 0], fov_y=60.0,
                 width=16, height=16)
    fast = trace_camera(mesh, cam)
    assert_same_segments(fast, trace_segments(mesh, *cam.rays()))
    assert np.count_nonzero(fast.tet == 1) > 10
