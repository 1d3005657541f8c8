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
    seconds: float = 0.0

    @property
    def n_cells(self) -> int:
        return len(self.records)


def _face_keys(tri: np.ndarray, n_points: int):
    """One sortable key per face (its three sorted point indices)."""
    if n_points ** 3 < 2 ** 63:
        return (tri[..., 0] * n_points + tri[..., 1]) * n_points + tri[..., 2]
    return None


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
    e1, e2, e3 = pos[:, 1] - pos[:, 0], pos[:, 2] - pos[:, 0], pos[:, 3] - pos[:, 0]
    det = np.einsum("ij,ij->i", e1, np.cross(e2, e3))
    flip = det < 0
    if flip.any():
        tets = tets.copy()
        tets[flip, 2], tets[flip, 3] = tets[flip, 3].copy(), tets[flip, 2].copy()
        pos[flip, 2], pos[flip, 3] = pos[flip, 3].copy(), pos[flip, 2].copy()

    tri = np.sort(tets[:, _FACE_VERTS], axis=2)                     # (m, 4, 3) canonical face vertices
    pa = p[tri[..., 0]]
    n = np.cross(p[tri[..., 1]] - pa, p[tri[..., 2]] - pa)
    norm = np.sqrt(np.einsum("mfc,mfc->mf", n, n))
    ok = np.all(norm > 0, axis=1)
    n /= np.where(norm > 0, norm, 1.0)[..., None]
    # Lexicographically positive normal (raycast.py's canonical plane).
    lead = np.where(n[..., 0] != 0, n[..., 0], np.where(n[..., 1] != 0, n[..., 1], n[..., 2]))
    n[lead < 0] *= -1.0
    w = -np.einsum("mfc,mfc->mf", n, pa)
    opp = np.einsum("mfc,mfc->mf", n, pos) + w                      # vertex f is opposite face f
    ok &= np.all(opp != 0, axis=1)
    inward = np.where(opp > 0, 1.0, -1.0)
    n_in = n * inward[..., None]
    planes = np.concatenate([n_in, (w * inward)[..., None]], axis=-1)  # (m, 4, 4)

    good = ok & (det != 0) & ~np.asarray(mesh.degenerate, bool)
    # grad(barycentric k) = n_k / d_k with d_k = |opp_k| > 0 the height of vertex k.
    height = np.where(good[:, None], np.abs(opp), 1.0)
    bary_grad = n_in[:, 1:] / height[:, 1:, None]                   # (m, 3, 3): k = 1..3
    fields = np.column_stack([mesh.scalar, mesh.gmag, mesh.gradient]).astype(np.float64)   # (n, 5)
    vals = fields[tets]                                             # (m, 4, 5)
    lin = np.zeros((m, 5, 4))                                       # (gradient, value at P0) per field
    for k in range(1, 4):
        lin[..., :3] += (vals[:, k] - vals[:, 0])[:, :, None] * bary_grad[:, None, k - 1]
    lin[~good, :, :3] = 0.0
    lin[..., 3] = vals[:, 0]

    records = np.empty((m, 48), np.float32)
    records[:, :12] = pos.reshape(m, 12)
    records[:, 12:28] = planes.reshape(m, 16)
    records[:, 28:] = lin.reshape(m, 20)
    drawable = good & np.isfinite(records).all(axis=1)

    centroids = pos.mean(axis=1) + origin
    s, g = np.asarray(mesh.scalar)[tets], np.asarray(mesh.gmag)[tets]
    boxes = (s.min(axis=1), s.max(axis=1), g.min(axis=1), g.max(axis=1))
    adjacency = _adjacency(tri, n_in, points, drawable, m)
    return CellTable(records, origin, drawable, centroids, boxes, adjacency,
                     float(np.linalg.norm(hi - lo)) or 1.0, time.perf_counter() - clock)


def _adjacency(tri, n_in, points, active, m) -> CellAdjacency:
    """Interior faces between two active cells, from the canonical faces already sorted per cell."""
    cells = np.nonzero(active)[0]
    faces = tri[cells].reshape(-1, 3)
    keys = _face_keys(faces, len(points))
    order = np.argsort(keys, kind="stable") if keys is not None else np.lexsort((faces[:, 2], faces[:, 1], faces[:, 0]))
    if keys is not None:
        ks = keys[order]
        same = ks[1:] == ks[:-1]
    else:
        fs = faces[order]
        same = np.all(fs[1:] == fs[:-1], axis=1)
    first = np.nonzero(same)[0]
    i, j = order[first], order[first + 1]   # non-manifold faces keep consecutive pairs
    a, b = cells[i // 4], cells[j // 4]
    # The normal from a into b is minus a's inward normal of that face.
    normal = -n_in[a, i % 4]
    anchor = points[tri[a, i % 4, 0]]
    return CellAdjacency(a, b, normal, anchor, m, int(len(faces) - 2 * len(first)))
