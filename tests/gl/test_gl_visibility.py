"""Visibility orders (numpy only; no GL needed)."""
from __future__ import annotations

import subprocess
import sys

import numpy as np

from bivar.core.camera import Camera
from bivar.core.mesh import build_mesh
from bivar.core.tetrahedralize import freudenthal_structured
from bivar.core.visibility import (CellAdjacency, _view_arcs, cell_adjacency, cell_centroids, centroid_order,
                                   mpvo_order, visibility_order)


def grid(n=3):
    axis = np.linspace(0.0, 1.0, n + 1)
    k, j, i = np.meshgrid(axis, axis, axis, indexing="ij")
    p = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)
    return build_mesh(p, freudenthal_structured((n + 1,) * 3, p), p[:, 0], scalar_name="x")


CAMERAS = [Camera([2.5, -1.7, 1.9], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=8, height=8),
           Camera([0.4, 0.45, 0.5], [1, 1, 1], [0, 0, 1], fov_y=60.0, width=8, height=8),   # inside
           Camera([3, 3, 3], [0, 0, 0], [0, 0, 1], ortho_height=2.0, width=8, height=8)]


def test_adjacency_counts():
    mesh = grid(2)
    adj = cell_adjacency(mesh)
    # 48 tets * 4 faces = 192 = 2 * interior + boundary; the cube's surface has 6 * 4 * 2 = 48 triangles.
    assert adj.n_boundary_faces == 48 and len(adj.a) == (192 - 48) // 2
    # normals point from a into b
    c = cell_centroids(mesh)
    assert np.all(np.einsum("ij,ij->i", adj.normal, c[adj.b] - c[adj.a]) > 0)


def test_mpvo_respects_every_arc_on_a_convex_mesh():
    mesh = grid()
    adj = cell_adjacency(mesh)
    for camera in CAMERAS:
        for method in ("mpvo",):
            order, info = mpvo_order(mesh, camera, adj, method=method)
            assert info.exact_graph and info.cells_in_cycles == 0
            assert sorted(order) == list(range(mesh.n_tets))
            rank = np.empty(mesh.n_tets, int)
            rank[order] = np.arange(len(order))
            src, dst = _view_arcs(adj, camera)
            assert np.all(rank[src] < rank[dst])


def test_centroid_order_is_farthest_first():
    mesh = grid()
    camera = CAMERAS[0]
    order = centroid_order(mesh, camera)
    d = np.linalg.norm(cell_centroids(mesh)[order] - camera.position, axis=1)
    assert np.all(np.diff(d) <= 1e-12)


def test_subset_keeps_the_full_graph_order():
    mesh = grid()
    camera = CAMERAS[0]
    full, _ = visibility_order(mesh, camera, "mpvo")
    cells = np.arange(0, mesh.n_tets, 3)
    part, _ = visibility_order(mesh, camera, "mpvo", cells=cells)
    assert np.array_equal(part, full[np.isin(full, cells)])


def test_cycle_falls_back_to_centroid_order():
    mesh = grid(1)  # 6 tets
    # A made-up "behind" relation 0 -> 1 -> 2 -> 0 (every arc faces the eye at the origin).
    camera = Camera([0, 0, 0], [0, 0, -1], [0, 1, 0], fov_y=30.0, width=4, height=4)
    adj = CellAdjacency(a=np.array([0, 1, 2]), b=np.array([1, 2, 0]), normal=np.tile([0.0, 0.0, 1.0], (3, 1)),
                        anchor=np.tile([0.0, 0.0, -1.0], (3, 1)), n_cells=6, n_boundary_faces=0)
    order, info = mpvo_order(mesh, camera, adj)
    assert not info.exact_graph and info.cells_in_cycles == 3
    assert sorted(order) == list(range(6))
    # 3, 4, 5 have no arcs and come from the sort; 0, 1, 2 follow in centroid order.
    key = np.linalg.norm(cell_centroids(mesh)[[0, 1, 2]], axis=1)
    assert list(order[3:]) == list(np.array([0, 1, 2])[np.argsort(-key, kind="stable")])


def test_core_and_shader_assembly_import_without_gl():
    code = ("import sys; sys.modules['moderngl'] = None; sys.modules['bpy'] = None\n"
            "import bivar.core.visibility, bivar.shaderlib, bivar.core.tables\n"
            "bivar.shaderlib.assemble('pt.frag', defines={'MODE_1D': True, 'N_KNOTS': 2, 'NEEDS_FB_TABLE': True})\n"
            "import bivar.plan; bivar.plan.FramePlanner\n")
    subprocess.run([sys.executable, "-c", code], check=True)
