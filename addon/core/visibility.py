"""Visibility order of tetrahedra for back-to-front compositing (numpy only).

Two orders, both back to front (the first index is drawn first):

- :func:`centroid_order`: cells by decreasing distance of their centroid from
  the eye (along the view direction for an orthographic camera). What VTK's
  projected-tetrahedra mapper does; it is only approximate: two neighbours
  can be swapped where a big cell's centroid is nearer than a small one in
  front of it.
- :func:`mpvo_order`: Williams' MPVO, a topological sort of the cell adjacency
  graph in which every interior face is an arc from the cell behind it to the
  cell in front of it (as seen from the eye). For a convex mesh and a view
  whose "behind" relation has no cycle this order is exact. Cells that Kahn's
  algorithm cannot place (they lie on or behind a cycle) are appended in
  centroid order, the safe fallback, and counted. For non-convex meshes
  (gaps between parts of the mesh along a ray) the adjacency says nothing
  across the gap; there the farther cell goes first (as in Williams' MPVONC;
  a heuristic there, see the measured errors in tests/gl/test_gl_render.py).

The adjacency (:class:`CellAdjacency`) depends on the mesh only and is built
once; an order costs a few vectorized passes per view.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_FACE_VERTS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]], dtype=np.int64)


def _view_key(points: np.ndarray, camera) -> np.ndarray:
    """Distance-like key of points from the eye (larger = farther)."""
    forward, _, _ = camera.basis()
    if camera.is_ortho:
        return (points - camera.position) @ forward
    diff = points - camera.position
    return np.einsum("ij,ij->i", diff, diff)


def cell_centroids(mesh) -> np.ndarray:
    """(m, 3) centroids of all cells."""
    return mesh.points[mesh.tets].mean(axis=1)


def centroid_order(mesh, camera, cells=None, centroids=None) -> np.ndarray:
    """Cells sorted back to front by centroid distance.

    Parameters
    ----------
    mesh : TetMesh
    camera : Camera
    cells : (k,) int, optional
        Subset to sort (default: all cells).
    centroids : (m, 3), optional
        Precomputed :func:`cell_centroids`.

    Returns
    -------
    (k,) int64 cell indices, farthest first.
    """
    centroids = cell_centroids(mesh) if centroids is None else centroids
    cells = np.arange(mesh.n_tets) if cells is None else np.asarray(cells, np.int64)
    key = _view_key(centroids[cells], camera)
    return cells[np.argsort(-key, kind="stable")]


@dataclass
class CellAdjacency:
    """Interior faces of a mesh: the two cells and the face plane.

    Attributes
    ----------
    a, b : (f,) int64 cells sharing each interior face
    normal : (f, 3) float64 face normal pointing from ``a`` into ``b``
    anchor : (f, 3) float64 a vertex of the face
    n_cells : int
    n_boundary_faces : int
    """

    a: np.ndarray
    b: np.ndarray
    normal: np.ndarray
    anchor: np.ndarray
    n_cells: int
    n_boundary_faces: int


def cell_adjacency(mesh, active=None) -> CellAdjacency:
    """Interior faces shared by two active cells (default: the non-degenerate ones)."""
    active = ~np.asarray(mesh.degenerate, bool) if active is None else np.asarray(active, bool)
    cells = np.nonzero(active)[0]
    tets = np.asarray(mesh.tets, np.int64)[cells]
    faces = np.sort(tets[:, _FACE_VERTS], axis=2).reshape(-1, 3)
    owner = np.repeat(cells, 4)
    opposite = tets.reshape(-1)  # local vertex f is opposite face f
    order = np.lexsort((faces[:, 2], faces[:, 1], faces[:, 0]))
    fs = faces[order]
    same = np.all(fs[1:] == fs[:-1], axis=1)
    first = np.nonzero(same)[0]
    i, j = order[first], order[first + 1]
    # Non-manifold faces (three or more cells) keep only consecutive pairs.
    a, b = owner[i], owner[j]
    p = mesh.points
    tri = faces[i]
    pa = p[tri[:, 0]]
    normal = np.cross(p[tri[:, 1]] - pa, p[tri[:, 2]] - pa)
    # Orient from a to b: a's opposite vertex lies on the negative side.
    side = np.einsum("ij,ij->i", normal, p[opposite[i]] - pa)
    normal = np.where((side > 0)[:, None], -normal, normal)
    n_boundary = len(faces) - 2 * len(first)
    return CellAdjacency(a, b, normal, pa, mesh.n_tets, int(n_boundary))


@dataclass
class OrderInfo:
    """How an order was obtained."""

    method: str
    exact_graph: bool          # every active cell placed by the topological sort
    cells_in_cycles: int = 0   # cells appended in centroid order instead
    levels: int = 0


def _view_arcs(adjacency: CellAdjacency, camera):
    """Arcs (src, dst): src is behind dst as seen from the eye, across a shared face."""
    forward, _, _ = camera.basis()
    if camera.is_ortho:
        toward_eye = np.broadcast_to(-forward, adjacency.anchor.shape)
    else:
        toward_eye = camera.position - adjacency.anchor
    facing = np.einsum("ij,ij->i", adjacency.normal, toward_eye)
    # facing > 0: the eye is on b's side, so b is in front: draw a before b.
    src = np.where(facing > 0, adjacency.a, adjacency.b)
    dst = np.where(facing > 0, adjacency.b, adjacency.a)
    keep = facing != 0  # a face seen edge-on constrains nothing
    return src[keep], dst[keep]


def mpvo_order(mesh, camera, adjacency: CellAdjacency | None = None, cells=None,
               centroids=None, method: str = "mpvo") -> tuple[np.ndarray, OrderInfo]:
    """Back-to-front order by a topological sort of the adjacency graph (MPVO).

    Kahn's algorithm over the "behind" arcs of all active cells, one ready
    front at a time (vectorized). ``method="mpvo"``: each cell gets the
    priority max(-centroid distance, the priorities of the cells behind it),
    and cells are drawn by (priority, front): every arc is kept (exact for
    convex meshes) and across the gaps of a non-convex mesh the farther cell
    goes first, as Williams' MPVONC does. It replaced a heap-based Kahn
    (farthest ready cell first) that gave the same errors on the samples at
    3.6-4x the time (Blunt Fin 245-307 ms -> 67-84 ms per view).
    (A variant that drew the fronts in order, each sorted by centroid, was
    removed: 20% faster, but it placed near cells of an early front before
    far cells behind a gap: LOx 2.4e-4 / 1.5e-2 RMSE / max abs at 192^2.)

    Parameters
    ----------
    mesh : TetMesh
    camera : Camera
    adjacency : CellAdjacency, optional
        From :func:`cell_adjacency` (built here when not given).
    cells : (k,) int, optional
        Cells to return, in order (default: the non-degenerate ones). The sort
        itself runs over the whole graph, so cells that are culled still
        order their neighbours.

    Returns
    -------
    order : (k,) int64, farthest first
    info : OrderInfo
    """
    adjacency = cell_adjacency(mesh) if adjacency is None else adjacency
    centroids = cell_centroids(mesh) if centroids is None else centroids
    m = mesh.n_tets
    src, dst = _view_arcs(adjacency, camera)
    key = _view_key(centroids, camera)
    active = ~np.asarray(mesh.degenerate, bool)
    indeg = np.bincount(dst, minlength=m)
    by_src = np.argsort(src, kind="stable")
    dst_sorted = dst[by_src]
    start = np.searchsorted(src[by_src], np.arange(m + 1))
    levels = 0
    if method == "mpvo":
        # Vectorized: level by level (Kahn's fronts), each cell gets the
        # priority max(-distance, priorities of the cells behind it); drawing
        # by (priority, level) keeps every arc (a cell's priority and level
        # are at least its predecessors') and, where the graph says nothing
        # (across gaps of a non-convex mesh), draws the farther cell first.
        priority = np.where(active, -key, np.inf)
        level = np.full(m, -1, np.int64)
        frontier = np.nonzero(active & (indeg == 0))[0]
        while len(frontier):
            level[frontier] = levels
            levels += 1
            counts = start[frontier + 1] - start[frontier]
            total = int(counts.sum())
            if total == 0:
                break
            offsets = np.repeat(start[frontier] - np.cumsum(counts) + counts, counts) + np.arange(total)
            targets = dst_sorted[offsets]
            np.maximum.at(priority, targets, np.repeat(priority[frontier], counts))
            np.subtract.at(indeg, targets, 1)
            targets = np.unique(targets)
            frontier = targets[indeg[targets] == 0]
        placed = np.nonzero(level >= 0)[0]
        order = placed[np.lexsort((level[placed], priority[placed]))]
    else:
        raise ValueError(f"unknown MPVO variant {method!r}")
    n_left = int(active.sum()) - len(order)
    if n_left > 0:
        # Cells on or behind a cycle of the "behind" relation: centroid order.
        seen = np.zeros(m, bool)
        seen[order] = True
        rest = np.nonzero(active & ~seen)[0]
        order = np.concatenate([order, rest[np.argsort(-key[rest], kind="stable")]])
    info = OrderInfo(method, n_left == 0, n_left, levels)
    if cells is not None:
        want = np.zeros(m, bool)
        want[np.asarray(cells, np.int64)] = True
        order = order[want[order]]
    return order.astype(np.int64), info


ORDERS = ("mpvo", "centroid")


def visibility_order(mesh, camera, method: str = "mpvo", cells=None, adjacency=None, centroids=None):
    """Back-to-front order by ``method`` (one of :data:`ORDERS`); returns (order, info)."""
    if method == "centroid":
        if cells is None:
            cells = np.nonzero(~np.asarray(mesh.degenerate, bool))[0]
        return centroid_order(mesh, camera, cells, centroids), OrderInfo("centroid", False)
    if method == "mpvo":
        return mpvo_order(mesh, camera, adjacency, cells, centroids, method=method)
    raise ValueError(f"unknown visibility order {method!r}; expected one of {', '.join(ORDERS)}")
