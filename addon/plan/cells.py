"""Per-mesh preparation for the GPU passes (once per mesh, never per view or transform).

:func:`prepare_cells` turns a `TetMesh` into a :class:`CellTable`: the 48
floats per cell the vertex stage reads, in the mesh's own frame relative to
its bounding-box centre (an object's transform is a uniform, so moving a
volume rebuilds nothing), plus what culling and ordering need (value boxes,
centroids, the face adjacency).

Layout per cell (12 vec4): positions P0..P3 packed in 3 vec4 (cells with
negative orientation get vertices 2 and 3 swapped, so the faces' winding is
outward); 4 inward face planes ``(n, w)`` with ``n.x + w >= 0`` inside, ``n``
the unit normal of the face's canonical plane (from its vertices sorted by
global index, as in ``raycast.py``, so the two cells of a face store exactly
negated planes); and the linear functions ``(grad, value at P0)`` of s, g and
the three components of the per-vertex gradient (anchored at the cell's own
vertex, so evaluating them never cancels).

The field gradients come from the face planes (``grad f = sum_k (f_k - f_0)
n_k / d_k``, ``d_k`` the distance of vertex k from its opposite face), and
the adjacency from the same sorted faces: no 3x3 inverses, one face sort.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.visibility import CellAdjacency

_FACE_VERTS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]], dtype=np.int64)


@dataclass
class CellTable:
    """A mesh prepared for drawing.

    Attributes
    ----------
    records : (m, 48) float32, the per-cell data (module docstring), cell frame
    origin : (3,) float64, the mesh-frame point the records are relative to
    drawable : (m,) bool, cells the pass can draw (non-degenerate, finite, flat-free)
    centroids : (m, 3) float64, mesh frame
    boxes : (s_min, s_max, g_min, g_max), each (m,)
    adjacency : CellAdjacency over the drawable cells
    arc_faces : (arcs, 2) int8, the local face (opposite local vertex f) of each arc's cells a and b
    diagonal : float, the bounding box's diagonal (mesh frame)
    seconds : float, preparation time
    """

    records: np.ndarray
    origin: np.ndarray
    drawable: np.ndarray
    centroids: np.ndarray
    boxes: tuple
    adjacency: CellAdjacency
    diagonal: float
    arc_faces: np.ndarray | None = None
    seconds: float = 0.0

    @property
    def n_cells(self) -> int:
        return len(self.records)


def _sort4(tets: np.ndarray) -> np.ndarray:
    """(m, 4) local vertex order that sorts each cell's point indices (a sorting network on packed keys)."""
    packed = [tets[:, k] * 4 + k for k in range(4)]
    for i, j in ((0, 1), (2, 3), (0, 2), (1, 3), (1, 2)):
        lo, hi = np.minimum(packed[i], packed[j]), np.maximum(packed[i], packed[j])
        packed[i], packed[j] = lo, hi
    return np.stack([k & 3 for k in packed], axis=1)


def _cross(u, v):
    return np.stack([u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1], u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2],
                     u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]], axis=-1)


def prepare_cells(mesh) -> CellTable:
    import time

    clock = time.perf_counter()
    points = np.asarray(mesh.points, np.float64)
    lo, hi = (points.min(axis=0), points.max(axis=0)) if len(points) else (np.zeros(3), np.zeros(3))
    origin = 0.5 * (lo + hi)
    p = points - origin
    tets = np.asarray(mesh.tets, np.int64)
    m = len(tets)

    pos = p[tets]                                                   # (m, 4, 3)
    det = np.einsum("ij,ij->i", pos[:, 1] - pos[:, 0], _cross(pos[:, 2] - pos[:, 0], pos[:, 3] - pos[:, 0]))
    flip = det < 0
    if flip.any():
        tets = tets.copy()
        tets[flip, 2], tets[flip, 3] = tets[flip, 3].copy(), tets[flip, 2].copy()
        pos[flip, 2], pos[flip, 3] = pos[flip, 3].copy(), pos[flip, 2].copy()

    # Canonical faces: the face opposite sorted position k has the other three
    # sorted positions, in order; its plane comes from those positions alone,
    # so the two cells of a face compute it bit for bit alike.
    perm = _sort4(tets)                                             # local vertex at sorted position k
    spos = np.take_along_axis(pos, perm[:, :, None], axis=1)        # positions in sorted-index order
    others = ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))
    # Filled in place, one face at a time: on this kind of machine every large
    # temporary costs more in page faults than its arithmetic.
    planes_sorted = np.empty((m, 4, 4))                             # inward (n, w), face opposite sorted k
    height = np.empty((m, 4))                                       # distance of sorted vertex k from its face
    ok = ~np.asarray(mesh.degenerate, bool) & (det != 0)
    for k, (a, b, c) in enumerate(others):
        n = _cross(spos[:, b] - spos[:, a], spos[:, c] - spos[:, a])
        norm = np.sqrt(np.einsum("ij,ij->i", n, n))
        ok &= norm > 0
        n /= np.where(norm > 0, norm, 1.0)[:, None]
        # Lexicographically positive normal (raycast.py's canonical plane).
        lead = np.where(n[:, 0] != 0, n[:, 0], np.where(n[:, 1] != 0, n[:, 1], n[:, 2]))
        n[lead < 0] *= -1.0
        w = -np.einsum("ij,ij->i", n, spos[:, a])
        opp = np.einsum("ij,ij->i", n, spos[:, k]) + w
        ok &= opp != 0
        inward = np.where(opp > 0, 1.0, -1.0)
        planes_sorted[:, k, :3] = n * inward[:, None]
        planes_sorted[:, k, 3] = w * inward
        height[:, k] = np.where(ok, np.abs(opp), 1.0)
    good = ok

    # grad f = sum_k (f_k - f_0) n_k / d_k over the sorted vertices (the term of local vertex 0 is 0),
    # for the five fields at once: (m, 5, 4) @ (m, 4, 3).
    sorted_tets = np.take_along_axis(tets, perm, axis=1)
    fields = np.column_stack([mesh.scalar, mesh.gmag, mesh.gradient]).astype(np.float64)   # (n, 5)
    v = fields[sorted_tets]                                         # (m, 4, 5)
    v0 = fields[tets[:, 0]]                                         # (m, 5)
    grad = np.matmul(np.transpose(v - v0[:, None], (0, 2, 1)), planes_sorted[:, :, :3] / height[:, :, None])
    grad[~good] = 0.0
    s_box = (v[:, :, 0].min(axis=1), v[:, :, 0].max(axis=1))
    g_box = (v[:, :, 1].min(axis=1), v[:, :, 1].max(axis=1))

    # Cast each block to float32 before the strided write into the records (numpy's casting copy is slow there).
    records = np.empty((m, 48), np.float32)
    records[:, :12] = pos.reshape(m, 12).astype(np.float32)
    cell_planes = np.empty((m, 4, 4), np.float32)                   # by local vertex: face f opposite vertex f
    np.put_along_axis(cell_planes, perm[:, :, None], planes_sorted.astype(np.float32), axis=1)
    records[:, 12:28] = cell_planes.reshape(m, 16)
    lin = np.empty((m, 5, 4), np.float32)                           # (gradient, value at P0) per field
    lin[:, :, :3] = grad
    lin[:, :, 3] = v0
    records[:, 28:] = lin.reshape(m, 20)
    drawable = good & np.isfinite(records).all(axis=1)

    centroids = pos.mean(axis=1) + origin
    adjacency, arc_sorted = _adjacency(sorted_tets, planes_sorted, points, origin, drawable)
    # Sorted face positions -> local faces (face f is opposite local vertex f).
    arc_faces = np.stack([perm[adjacency.a, arc_sorted[:, 0]], perm[adjacency.b, arc_sorted[:, 1]]], axis=1)
    return CellTable(records, origin, drawable, centroids, (*s_box, *g_box), adjacency,
                     float(np.linalg.norm(hi - lo)) or 1.0, arc_faces.astype(np.int8), time.perf_counter() - clock)


def _adjacency(sorted_tets, planes_sorted, points, origin, active) -> tuple:
    """Interior faces between two active cells (equal face keys from the sorted point indices), and seams.

    Returns the `CellAdjacency` and (arcs, 2) the sorted face position of each arc's face in a and in b.
    """
    m, n_points = len(sorted_tets), len(points)
    cells = np.nonzero(active)[0]
    t = sorted_tets[cells]
    a_, b_, c_, d_ = t[:, 0], t[:, 1], t[:, 2], t[:, 3]
    faces = ((b_, c_, d_), (a_, c_, d_), (a_, b_, d_), (a_, b_, c_))   # opposite sorted position k
    if n_points ** 3 < 2 ** 63:
        keys = np.stack([(x * n_points + y) * n_points + z for x, y, z in faces], axis=1).reshape(-1)
        order = np.argsort(keys)   # equal keys end up adjacent; their order does not matter
        ks = keys[order]
        same = ks[1:] == ks[:-1]
    else:
        tri = np.stack([np.stack(f, axis=1) for f in faces], axis=1).reshape(-1, 3)
        order = np.lexsort((tri[:, 2], tri[:, 1], tri[:, 0]))
        fs = tri[order]
        same = np.all(fs[1:] == fs[:-1], axis=1)
    first = np.nonzero(same)[0]
    i, j = order[first], order[first + 1]   # non-manifold faces keep consecutive pairs
    shared = np.zeros(len(order), bool)
    shared[first] = shared[first + 1] = True
    boundary = order[~shared]
    a, b = cells[i // 4], cells[j // 4]
    plane = planes_sorted[a, i % 4]          # a's inward plane of the face, relative to the origin
    seam_a, seam_b, seam_plane, seam_k = _seam_pairs(boundary, cells, t, planes_sorted, points, origin)
    a, b, plane = np.concatenate([a, seam_a]), np.concatenate([b, seam_b]), np.concatenate([plane, seam_plane])
    sorted_k = np.concatenate([np.stack([i % 4, j % 4], axis=1), seam_k])
    # The normal from a into b is minus a's inward normal; the foot of the origin is on the face's plane.
    return (CellAdjacency(a, b, -plane[:, :3], origin - plane[:, 3:] * plane[:, :3], m, int(len(boundary))),
            sorted_k)


_OTHERS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])


def _seam_pairs(boundary, cells, t, planes_sorted, points, origin):
    """Cells facing each other across a non-conforming seam: (a, b, a's inward plane of its face, (q, 2) the
    sorted face positions of the two faces).

    Two boundary faces of different cells that share an edge (by position:
    seams often duplicate their points), lie in one plane with opposite
    outward normals and overlap (their third vertices on the same side of the
    edge) touch along the seam although no face is shared, e.g. where the two
    sides split the seam's quads along different diagonals. The adjacency
    needs an arc between them, or the order across the seam falls back to
    centroid distance (LOx post: 1.2e-4 max abs in 1d mode at 512x512).
    """
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4)), np.zeros((0, 2), np.int64))
    if len(boundary) < 2:
        return empty
    owner = cells[boundary // 4]
    k = boundary % 4
    verts = np.take_along_axis(t[boundary // 4], _OTHERS[k], axis=1)          # (f, 3) point ids
    # Points by position (relative 1e-9 of the mesh's extent), only the boundary's.
    ids, inverse = np.unique(verts, return_inverse=True)
    scale = float(np.abs(points[ids] - origin).max()) or 1.0
    rounded = np.round((points[ids] - origin) / (scale * 1e-9)).astype(np.int64)
    _, canon = np.unique(rounded, axis=0, return_inverse=True)
    cv = canon.reshape(-1)[inverse.reshape(-1)].reshape(-1, 3)
    n_canon = int(cv.max()) + 1
    slots = ((0, 1, 2), (0, 2, 1), (1, 2, 0))                                 # edge ends, third vertex
    face = np.repeat(np.arange(len(boundary)), 3)
    end0 = np.concatenate([cv[:, [e0]] for e0, _, _ in slots], axis=1).reshape(-1)
    end1 = np.concatenate([cv[:, [e1]] for _, e1, _ in slots], axis=1).reshape(-1)
    third = np.tile([s[2] for s in slots], len(boundary))
    key = np.minimum(end0, end1) * n_canon + np.maximum(end0, end1)
    by_edge = np.argsort(key)
    ks = key[by_edge]
    fi, fj, ti, tj = [], [], [], []
    for step in (1, 2, 3):     # a seam edge has up to four boundary faces
        hit = np.nonzero(ks[step:] == ks[:-step])[0]
        x, y = by_edge[hit], by_edge[hit + step]
        fi.append(face[x])
        fj.append(face[y])
        ti.append(third[x])
        tj.append(third[y])
    fi, fj, ti, tj = map(np.concatenate, (fi, fj, ti, tj))
    keep = owner[fi] != owner[fj]
    fi, fj, ti, tj = fi[keep], fj[keep], ti[keep], tj[keep]
    pi, pj = planes_sorted[owner[fi], k[fi]], planes_sorted[owner[fj], k[fj]]
    opposite = np.einsum("ij,ij->i", pi[:, :3], pj[:, :3]) < -1.0 + 1e-9
    p = points - origin
    vj = p[verts[fj]]                                                         # (q, 3, 3)
    coplanar = np.abs(np.einsum("qc,qvc->qv", pi[:, :3], vj) + pi[:, 3:]).max(axis=1) <= 1e-9 * scale
    # The shared edge (face i's two other vertices) and the two third vertices.
    vi = p[verts[fi]]
    rows = np.arange(len(fi))
    e0 = vi[rows, np.where(ti == 0, 1, 0)]
    e1 = vi[rows, np.where(ti == 2, 1, 2)]
    d = e1 - e0
    same_side = np.einsum("ij,ij->i", np.cross(d, vi[rows, ti] - e0), np.cross(d, vj[rows, tj] - e0)) > 0
    ok = opposite & coplanar & same_side
    if not ok.any():
        return empty
    # Face i's outward normal points into j's cell: the arc's plane is i's inward plane.
    pairs = np.unique(np.stack([owner[fi[ok]], owner[fj[ok]]], axis=1), axis=0, return_index=True)[1]
    sel = np.nonzero(ok)[0][pairs]
    return owner[fi[sel]], owner[fj[sel]], pi[sel], np.stack([k[fi[sel]], k[fj[sel]]], axis=1)
