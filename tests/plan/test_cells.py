"""The per-mesh cell tables (bivar.plan.cells) against independent constructions."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bivar.core.mesh import build_mesh
from bivar.core.visibility import cell_adjacency
from bivar.plan import prepare_cells
from bivar.plan import cells as cells_module
from bivar.plan.rays import build_ray_tables
from support import grid_mesh


def shuffled(mesh, seed=5):
    """The same mesh with its points renumbered and its cells and their vertices in random order:
    the point indices of a cell are far apart (the faces' keys take the hashed match)."""
    rng = np.random.default_rng(seed)
    relabel = rng.permutation(mesh.n_points)
    points = np.empty_like(mesh.points)
    points[relabel] = mesh.points
    tets = relabel[mesh.tets][rng.permutation(mesh.n_tets)]
    tets = np.take_along_axis(tets, rng.permuted(np.tile(np.arange(4), (len(tets), 1)), axis=1), axis=1)
    scalar = np.empty_like(mesh.scalar)
    scalar[relabel] = mesh.scalar
    return build_mesh(points, tets, scalar, scalar_name="f")


def pairs(a, b):
    ab = np.sort(np.stack([a, b], axis=1), axis=1)
    return ab[np.lexsort(ab.T[::-1])]


@pytest.mark.parametrize("make", [lambda: grid_mesh(5), lambda: shuffled(grid_mesh(5))], ids=["grid", "shuffled"])
def test_adjacency_is_the_shared_faces(make):
    """The arcs are exactly the faces shared by two cells (core.visibility's lexsort construction),
    oriented from a into b, with the foot of each face's plane on the face."""
    mesh = make()
    table = prepare_cells(mesh)
    reference = cell_adjacency(mesh)
    adj = table.adjacency
    assert np.array_equal(pairs(adj.a, adj.b), pairs(reference.a, reference.b))
    assert adj.n_boundary_faces == reference.n_boundary_faces == 6 * 2 * 5 * 5
    # normal from a into b: a's centroid behind the face, b's in front
    c = table.centroids
    assert (np.einsum("ij,ij->i", adj.normal, c[adj.a] - adj.anchor) < 0).all()
    assert (np.einsum("ij,ij->i", adj.normal, c[adj.b] - adj.anchor) > 0).all()
    # the arcs' local faces hold exactly negated planes in the two records
    planes = table.records[:, 12:28].reshape(-1, 4, 4)
    assert np.array_equal(planes[table.arc_a, table.arc_faces[:, 0]], -planes[table.arc_b, table.arc_faces[:, 1]])


def test_hashed_and_packed_face_matches_agree():
    """The packed keys (point indices near each other), the hash checked by the full key, and the
    hash checked by the points (more than 2^21 points) find the same faces."""
    mesh = grid_mesh(6)
    table = prepare_cells(mesh)
    st = table._geometry.sorted_tets
    results = [cells_module._match_faces(st, table.drawable, mesh.n_points),
               cells_module._match_faces(st, table.drawable, mesh.n_points, hashed=True),
               cells_module._match_faces(st, table.drawable, 2 ** 22, hashed=True)]
    want_arcs, _, want_boundary = results[0]
    for arcs, sorted_k, boundary in results:
        assert np.array_equal(pairs(*arcs.T), pairs(*want_arcs.T))
        assert np.array_equal(sorted_k, arcs & 3)
        assert np.array_equal(np.sort(boundary), np.sort(want_boundary))


def test_hash_collisions_inside_a_run_still_pair_the_faces():
    """A run of equal hashes [face A, face B, face A'] (a collision between two faces) pairs A with A'."""
    sorted_tets = np.array([[0, 1, 2, 3], [0, 1, 2, 4], [5, 6, 7, 8]])
    a, a2, b = 4 * 0 + 3, 4 * 1 + 3, 4 * 2 + 0          # faces (0, 1, 2), (0, 1, 2), (6, 7, 8)
    faces = np.array([a, b, a2])
    for full in (None, np.array([[9, 9, 9, 12], [9, 9, 9, 12], [34, 9, 9, 9]], np.uint64)):
        same = cells_module._confirm(np.array([True, True]), faces.copy() if full is None else faces, sorted_tets,
                                     full)
        assert same.tolist() in ([True, False], [False, True])


def test_records_hold_the_oriented_cells_and_their_linear_fields():
    """Positions in the mesh's order with negative cells' vertices 2 and 3 swapped, and each field's
    gradient and value at P0 as a 3x3 solve per cell gives them (float64, stored as float32)."""
    mesh = shuffled(grid_mesh(4), seed=2)
    swap = np.arange(mesh.n_tets) % 3 == 0                      # build_mesh orients them: undo it for some
    tets = mesh.tets.copy()
    tets[swap, 2], tets[swap, 3] = mesh.tets[swap, 3], mesh.tets[swap, 2]
    mesh = dataclasses.replace(mesh, tets=tets)
    table = prepare_cells(mesh)
    t = mesh.tets.copy()
    p = mesh.points
    det = np.linalg.det(p[t[:, 1:]] - p[t[:, :1]])
    assert (det < 0).any() and (det > 0).any()                  # both orientations occur
    t[det < 0, 2], t[det < 0, 3] = mesh.tets[det < 0, 3], mesh.tets[det < 0, 2]
    pos = table.records[:, :12].reshape(-1, 4, 3)
    assert np.array_equal(pos, (p - table.origin)[t].astype(np.float32))
    values = np.column_stack([mesh.scalar, mesh.gmag, mesh.gradient])[t]          # (m, 4, 5)
    exact = np.linalg.solve(p[t[:, 1:]] - p[t[:, :1]], values[:, 1:] - values[:, :1])   # (m, 3, 5)
    lin = table.records[:, 28:].reshape(-1, 5, 4).astype(np.float64)
    assert np.array_equal(lin[:, :, 3], values[:, 0].astype(np.float32))
    err = np.abs(lin[:, :, :3] - exact.transpose(0, 2, 1)).max(axis=(0, 2))
    # float32 storage of float64 gradients: a few ulps of each field's largest gradient
    assert (err <= 4e-7 * np.abs(exact).max(axis=(0, 1))).all()


def test_with_fields_gives_a_fresh_builds_tables_and_shares_the_geometry():
    mesh = grid_mesh(5)
    step = dataclasses.replace(mesh, scalar=mesh.scalar ** 2 + 0.3, gradient=2 * mesh.scalar[:, None] * mesh.gradient,
                               gmag=2 * np.abs(mesh.scalar) * mesh.gmag)
    first = prepare_cells(mesh)
    first_rays = build_ray_tables(first)
    reused, fresh = first.with_fields(step), prepare_cells(step)
    assert not np.array_equal(reused.records, first.records)
    for name in ("records", "drawable", "centroids", "arc_a", "arc_b", "arc_faces"):
        assert np.array_equal(getattr(reused, name), getattr(fresh, name)), name
    assert all(np.array_equal(x, y) for x, y in zip(reused.boxes, fresh.boxes))
    assert reused.adjacency is first.adjacency                    # shared, not rebuilt
    assert np.array_equal(reused.adjacency.normal, fresh.adjacency.normal)
    # A later step: the fields' part alone, from the bases the first call kept; the same bits again.
    later = dataclasses.replace(mesh, scalar=np.sin(3 * mesh.scalar), gradient=3 * mesh.gradient,
                                gmag=3 * mesh.gmag)
    reused_later, fresh_later = reused.with_fields(later), prepare_cells(later)
    for name in ("records", "drawable", "centroids"):
        assert np.array_equal(getattr(reused_later, name), getattr(fresh_later, name)), name
    assert all(np.array_equal(x, y) for x, y in zip(reused_later.boxes, fresh_later.boxes))
    rays, fresh_rays = build_ray_tables(reused), build_ray_tables(fresh)
    assert rays.geo is first_rays.geo and rays.faces is first_rays.faces
    assert np.array_equal(rays.geo.view(np.int32), fresh_rays.geo.view(np.int32))   # the slots' bits
    for name in ("fields", "faces", "lo", "hi", "planes"):
        assert np.array_equal(getattr(rays, name), getattr(fresh_rays, name)), name


def test_later_steps_write_into_records_no_table_holds_and_never_into_held_ones():
    mesh = grid_mesh(4)
    steps = [dataclasses.replace(mesh, scalar=np.cos(k * mesh.scalar), gmag=(1 + k) * mesh.gmag) for k in range(6)]
    tables = [prepare_cells(steps[0])]
    for step in steps[1:3]:
        tables.append(tables[-1].with_fields(step))
    held = [t.records.copy() for t in tables]
    assert len({id(t.records) for t in tables}) == 3             # three tables alive: three arrays
    released, view = id(tables[1].records), tables[2].records[:, :3]
    del tables[1]                                                 # step 1's table let go: its array is free
    fourth = tables[-1].with_fields(steps[3])
    assert id(fourth.records) == released
    kept_by_view = id(tables.pop().records)                       # step 2's table let go, but a view holds its array
    fifth = fourth.with_fields(steps[4])
    assert id(fifth.records) not in (kept_by_view, id(fourth.records), id(tables[0].records))
    assert np.array_equal(view, held[2][:, :3]) and np.array_equal(tables[0].records, held[0])
    for table, step in ((fourth, steps[3]), (fifth, steps[4])):
        fresh = prepare_cells(step)
        assert np.array_equal(table.records, fresh.records) and np.array_equal(table.drawable, fresh.drawable)


def test_with_fields_rebuilds_where_the_drawable_cells_change_and_refuses_other_cells():
    mesh = grid_mesh(4)
    table = prepare_cells(mesh)
    scalar = mesh.scalar.copy()
    scalar[7] = np.nan                                            # the cells around point 7 become undrawable
    step = dataclasses.replace(mesh, scalar=scalar)
    reused, fresh = table.with_fields(step), prepare_cells(step)
    assert reused.drawable.sum() < table.drawable.sum()
    assert np.array_equal(reused.drawable, fresh.drawable)
    assert np.array_equal(pairs(reused.arc_a, reused.arc_b), pairs(fresh.arc_a, fresh.arc_b))
    assert reused.n_boundary_faces == fresh.n_boundary_faces > table.n_boundary_faces
    with pytest.raises(ValueError, match="points or cells differ"):
        table.with_fields(grid_mesh(3))


def test_blocks_on_threads_give_the_same_bits_as_one_after_another(monkeypatch):
    """The cell pass, the field pass and the ray tables in blocks of 64 cells on two threads (forced, whatever
    the machine's cores) equal the same blocks run one after another, bit for bit."""
    from bivar.core import blocks
    from bivar.plan import rays as rays_module

    mesh = shuffled(grid_mesh(5), seed=3)                        # 750 cells: 12 blocks
    step = dataclasses.replace(mesh, scalar=np.cos(mesh.scalar), gmag=2 * mesh.gmag)
    monkeypatch.setattr(cells_module, "BLOCK", 64)
    monkeypatch.setattr(rays_module, "BLOCK", 64)
    built = {}
    for n in (1, 2):
        monkeypatch.setattr(blocks, "cores", lambda n=n: n)
        table = prepare_cells(mesh)
        later = table.with_fields(step).with_fields(mesh)       # the first step's pass, then the fields' pass
        built[n] = (table, later, build_ray_tables(table), table.adjacency)
    (one, one_later, one_rays, one_adj), (two, two_later, two_rays, two_adj) = built[1], built[2]
    for name in ("records", "drawable", "centroids", "surfaces", "arc_a", "arc_b", "arc_faces"):
        assert blocks_equal(getattr(one, name), getattr(two, name)), name
    assert blocks_equal(one_later.records, two_later.records) and blocks_equal(one_later.records, one.records)
    for name in ("geo", "fields", "lo", "hi"):
        assert blocks_equal(getattr(one_rays, name), getattr(two_rays, name)), name
    assert blocks_equal(one_adj.normal, two_adj.normal) and blocks_equal(one_adj.anchor, two_adj.anchor)


def blocks_equal(a, b) -> bool:
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def test_surfaces_are_the_cells_face_areas():
    mesh = shuffled(grid_mesh(3, z_axis=[0.0, 1e-4, 0.5, 1.0]), seed=4)   # a sliver layer among them
    table = prepare_cells(mesh)
    p = mesh.points[mesh.tets]                                    # (m, 4, 3)
    area = sum(0.5 * np.linalg.norm(np.cross(p[:, b] - p[:, a], p[:, c] - p[:, a]), axis=1)
               for a, b, c in ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2)))
    assert np.allclose(table.surfaces, area, rtol=1e-10, atol=0)
