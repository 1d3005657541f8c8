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

How it stays cheap (measured on this 2-core machine, LOx 616k with the ray
tables: 0.43-0.50 s in later calls of a process, 0.47-0.79 s in the first,
which pays the page faults of its fresh output; docs/performance.md): the
per-cell arithmetic runs over blocks of `BLOCK` cells, components in
separate rows, so its temporaries stay in the caches instead of costing page
faults, and the blocks run on every core (`bivar.core.blocks`); the faces
are matched by one `np.sort` of integer keys that pack the face's three
point indices and the face's own index (no argsort, no lexsort), and the
adjacency's float64 planes, which only the projected tetrahedra's
visibility order reads, are computed when it first asks.
`CellTable.with_fields` reuses all of the geometry for a mesh with the same
points and cells and another field (a time series' next step).
"""
from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass

import numpy as np

from ..core.blocks import over_blocks
from ..core.mesh import same_bits
from ..core.visibility import CellAdjacency

#: Cells per block of the per-cell pass: its temporaries (about 1.2 KB a cell) fit in the caches.
BLOCK = 8192
#: The three sorted positions of the face opposite sorted position k (in increasing order).
_OTHERS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])
#: An odd 64-bit multiplier (2^64 / golden ratio): hashes face keys that do not fit beside their index.
_MIX = np.uint64(0x9E3779B97F4A7C15)


@dataclass
class CellTable:
    """A mesh prepared for drawing.

    Attributes
    ----------
    records : (m, 48) float32, the per-cell data (module docstring), cell frame
    origin : (3,) float64, the mesh-frame point the records are relative to
    drawable : (m,) bool, cells the pass can draw (non-degenerate, finite, flat-free)
    centroids : (m, 3) float64, mesh frame
    surfaces : (m,) float64, each cell's surface area (the cost model's fragment estimate; 0 where degenerate)
    boxes : (s_min, s_max, g_min, g_max), each (m,)
    diagonal : float, the bounding box's diagonal (mesh frame)
    arc_a, arc_b : (arcs,) int64, the two drawable cells of each shared face (and of each seam pair)
    arc_faces : (arcs, 2) int8, the local face (opposite local vertex f) of each arc's cells a and b
    n_boundary_faces : int, faces of drawable cells without a drawable cell beyond them
    seconds : float, preparation time (the lazy adjacency's included once built)
    adjacency : CellAdjacency over the drawable cells (a property, built on first use)
    """

    records: np.ndarray
    origin: np.ndarray
    drawable: np.ndarray
    centroids: np.ndarray
    surfaces: np.ndarray
    boxes: tuple
    diagonal: float
    arc_a: np.ndarray
    arc_b: np.ndarray
    arc_faces: np.ndarray
    n_boundary_faces: int
    seconds: float
    _geometry: "_Geometry"

    @property
    def n_cells(self) -> int:
        return len(self.records)

    @property
    def adjacency(self) -> CellAdjacency:
        """The shared faces as `CellAdjacency` (float64 planes, for the visibility order), built once."""
        g = self._geometry
        if g.adjacency is None:
            clock = time.perf_counter()
            plane = _instance_planes(g.points_t, g.sorted_tets[self.arc_a], g.arc_sorted[:, 0])
            # The normal from a into b is minus a's inward normal; the foot of the origin is on the face's plane.
            g.adjacency = CellAdjacency(self.arc_a, self.arc_b, -plane[:, :3],
                                        self.origin - plane[:, 3:] * plane[:, :3], self.n_cells,
                                        self.n_boundary_faces)
            self.seconds += time.perf_counter() - clock
        return g.adjacency

    @property
    def ray_geometry(self):
        """What `bivar.plan.rays.build_ray_tables` derives from the geometry alone (shared with `with_fields`)."""
        return self._geometry.ray_geometry

    @ray_geometry.setter
    def ray_geometry(self, value):
        self._geometry.ray_geometry = value

    def with_fields(self, mesh) -> "CellTable":
        """The table of `mesh`, which has this table's points and cells and other point fields.

        The positions, planes, adjacency, seams and (once built) the ray
        path's neighbour slots and boundary faces are shared; only the linear
        fields, the value boxes and the drawable cells are computed anew: the
        first call runs the whole per-cell pass and keeps its gradient bases
        on the shared geometry, later ones only the fields' part. Where
        the new fields make other cells undrawable (non-finite values), the
        adjacency changes with them and the table is built afresh.
        """
        g = self._geometry
        if not g.same_cells(mesh):
            raise ValueError("with_fields: the mesh's points or cells differ from the table's; prepare_cells it")
        clock = time.perf_counter()
        m = self.n_cells
        drawable, boxes = np.empty(m, bool), np.empty((4, m))
        records = g.records_buffer(m)
        if g.field_bases is None:   # the first step after a fresh build: the whole pass, keeping its bases
            g.field_bases = []
            _cell_pass(mesh, g.points_t, self.origin, records, drawable, boxes, bases=g.field_bases)
        else:                       # later steps: the geometric part of the records as it is, the fields anew
            np.copyto(records, self.records)   # one contiguous copy (a strided one of 28 columns is 10x slower)
            _field_pass(mesh, g, records, drawable, boxes)
        if not np.array_equal(drawable, self.drawable):
            return prepare_cells(mesh)
        return CellTable(records, self.origin, drawable, self.centroids, self.surfaces, tuple(boxes), self.diagonal,
                         self.arc_a,
                         self.arc_b, self.arc_faces, self.n_boundary_faces, time.perf_counter() - clock, g)


class _Geometry:
    """What `with_fields` and the lazy adjacency need from the geometry pass (shared by every step)."""

    def __init__(self, mesh, points_t, sorted_tets, arc_sorted):
        self.mesh_points, self.mesh_tets, self.mesh_degenerate = mesh.points, mesh.tets, mesh.degenerate
        self.points_t = points_t          # (3, n) float64, relative to the origin
        self.sorted_tets = sorted_tets    # (m, 4) int64, each cell's point indices, increasing
        self.arc_sorted = arc_sorted      # (arcs, 2) int8, the sorted face position in a and in b
        self.adjacency = None             # CellAdjacency, built on first use
        # Per block of the cell pass: ((4, 3, c) float64 gradient basis, (c,) with a basis, (c,) those with finite
        # positions and planes), kept by the first `with_fields` (a time series) so that later steps compute only
        # the fields (98 B per cell).
        self.field_bases = None
        self.ray_geometry = None          # the ray tables' geometric part, built on first use
        self.records_pool = []            # the records of this geometry's tables (`records_buffer`)
        self.lock = threading.Lock()      # steps may be prepared on several threads at once (`TimeSeries.prefetch`)

    def records_buffer(self, m: int) -> np.ndarray:
        """An (m, 48) float32 array for a new table's records: an earlier table's that nothing refers to any more
        (no table, no view: a view holds its base), else a new one.

        A time series' steps are each a new table of this geometry; a new array
        for each step's records (117 MB for 610k cells) costs its page faults
        every time, 0.06-0.3 s here against 0.01 s to write into one already
        mapped. Of the unused arrays one is reused and the others let go, so at
        most one outlives its table until the next step.
        """
        alone = [object()]
        with self.lock:
            unused = sys.getrefcount(alone[0])   # the count of an object that one list holds, seen as below
            free = [i for i in range(len(self.records_pool)) if sys.getrefcount(self.records_pool[i]) <= unused]
            kept = self.records_pool[free[0]] if free else np.empty((m, 48), np.float32)
            self.records_pool = [a for i, a in enumerate(self.records_pool) if i not in free] + [kept]
            return kept

    def same_cells(self, mesh) -> bool:
        return all(mine is theirs or same_bits(mine, theirs)
                   for mine, theirs in ((self.mesh_points, mesh.points), (self.mesh_tets, mesh.tets),
                                        (self.mesh_degenerate, mesh.degenerate)))


def _fields_t(mesh) -> np.ndarray:
    """(5, n) float64: s, g and the per-vertex gradient's components, one row each."""
    fields = np.empty((5, len(mesh.scalar)))
    fields[0], fields[1] = mesh.scalar, mesh.gmag
    fields[2:] = np.asarray(mesh.gradient, np.float64).T
    return fields


def _sort4(t: np.ndarray) -> tuple:
    """Each cell's point indices sorted (4, c), and the local vertex at each sorted position (4, c) (a sorting
    network on ``4 * index + local vertex``)."""
    packed = [t[k] * 4 + k for k in range(4)]
    for i, j in ((0, 1), (2, 3), (0, 2), (1, 3), (1, 2)):
        packed[i], packed[j] = np.minimum(packed[i], packed[j]), np.maximum(packed[i], packed[j])
    packed = np.stack(packed)
    return packed >> 2, packed & 3


def _plane(pa, pb, pc, popp, n=None):
    """Inward planes of faces (pa, pb, pc) (sorted point order) towards popp; each (3, c) float64.

    Returns (n (3, c), w (c,), the opposite vertex's distance (c,), ok (c,)): ``n`` is the unit
    normal of the face's canonical plane (lexicographically positive, from its sorted vertices
    only, so the two cells of a face get it bit for bit alike) turned towards popp, written into
    `n` where given.
    """
    ux, uy, uz = pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]
    vx, vy, vz = pc[0] - pa[0], pc[1] - pa[1], pc[2] - pa[2]
    n = np.empty((3, len(ux))) if n is None else n
    np.subtract(uy * vz, uz * vy, out=n[0])
    np.subtract(uz * vx, ux * vz, out=n[1])
    np.subtract(ux * vy, uy * vx, out=n[2])
    norm = np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    ok = norm > 0
    n /= np.where(ok, norm, 1.0)
    lead = np.where(n[0] != 0, n[0], np.where(n[1] != 0, n[1], n[2]))
    n *= np.where(lead < 0, -1.0, 1.0)
    w = -(n[0] * pa[0] + n[1] * pa[1] + n[2] * pa[2])
    opp = n[0] * popp[0] + n[1] * popp[1] + n[2] * popp[2] + w
    ok &= opp != 0
    inward = np.where(opp > 0, 1.0, -1.0)
    n *= inward
    return n, w * inward, np.abs(opp), ok


def _instance_planes(points_t, sorted_rows, k) -> np.ndarray:
    """(f, 4) float64 inward planes of the face opposite sorted position k of cells with sorted_rows (f, 4)."""
    planes = np.empty((len(k), 4))

    def block(cut):      # in blocks, as the cell pass: temporaries in the caches
        rows, at = sorted_rows[cut], k[cut]
        face = np.take_along_axis(rows, _OTHERS[at], axis=1)                  # (b, 3) point ids, increasing
        opposite = np.take_along_axis(rows, at[:, None].astype(np.int64), axis=1)[:, 0]
        n, w, _, _ = _plane(points_t[:, face[:, 0]], points_t[:, face[:, 1]], points_t[:, face[:, 2]],
                            points_t[:, opposite])
        planes[cut, :3], planes[cut, 3] = n.T, w

    over_blocks(block, len(k), 4 * BLOCK)
    return planes


def prepare_cells(mesh) -> CellTable:
    clock = time.perf_counter()
    points = np.asarray(mesh.points, np.float64)
    lo, hi = (points.min(axis=0), points.max(axis=0)) if len(points) else (np.zeros(3), np.zeros(3))
    origin = 0.5 * (lo + hi)
    points_t = np.ascontiguousarray((points - origin).T)                   # (3, n), a row per component
    m = len(mesh.tets)
    records, drawable, boxes = np.empty((m, 48), np.float32), np.empty(m, bool), np.empty((4, m))
    sorted_tets, perm, centroids = np.empty((m, 4), np.int64), np.empty((m, 4), np.int8), np.empty((m, 3))
    surfaces = np.empty(m)
    _cell_pass(mesh, points_t, origin, records, drawable, boxes, sorted_tets, perm, centroids, surfaces)

    arcs, arc_sorted, boundary = _match_faces(sorted_tets, drawable, len(points))
    seam_a, seam_b, seam_k = _seam_pairs(boundary, sorted_tets, points_t)
    a = np.concatenate([arcs[:, 0] >> 2, seam_a])
    b = np.concatenate([arcs[:, 1] >> 2, seam_b])
    arc_sorted = np.concatenate([arc_sorted, seam_k]).astype(np.int8)
    # Sorted face positions -> local faces (face f is opposite local vertex f).
    arc_faces = np.stack([perm[a, arc_sorted[:, 0]], perm[b, arc_sorted[:, 1]]], axis=1)
    geometry = _Geometry(mesh, points_t, sorted_tets, arc_sorted)
    geometry.records_pool.append(records)
    return CellTable(records, origin, drawable, centroids, surfaces, tuple(boxes),
                     float(np.linalg.norm(hi - lo)) or 1.0, a, b, arc_faces, int(len(boundary)),
                     time.perf_counter() - clock, geometry)


def _cell_pass(mesh, points_t, origin, records, drawable, boxes, sorted_tets=None, perm=None, centroids=None,
               surfaces=None, bases=None):
    """Fill the per-cell outputs block by block, the blocks on every core (sorted_tets, perm, centroids,
    surfaces: only where given; `bases`, a list, gets each block's gradient basis)."""
    tets = np.asarray(mesh.tets, np.int64)
    degenerate = np.asarray(mesh.degenerate, bool)
    fields_t = _fields_t(mesh)

    def block(cut):
        return _cell_block(points_t, fields_t, tets[cut].T, degenerate[cut], origin, records[cut], drawable[cut],
                           boxes[:, cut], *(None if out is None else out[cut]
                                            for out in (sorted_tets, perm, centroids, surfaces)))

    block_bases = over_blocks(block, len(tets), BLOCK)
    if bases is not None:
        bases.extend(block_bases)


def _field_pass(mesh, g, records, drawable, boxes):
    """The field part of the records (and the drawable cells, the value boxes) from the kept bases, block by
    block as the cell pass (`_block_fields`, the same code: the same bits as a fresh build)."""
    fields_t = _fields_t(mesh)
    first = np.asarray(mesh.tets[:, 0], np.int64)   # local vertex 0 (orientation swaps vertices 2 and 3 only)

    def block(cut):
        basis, ok, placed = g.field_bases[cut.start // BLOCK]
        _block_fields(fields_t, g.sorted_tets[cut].T, first[cut], basis, ok, placed, records[cut], drawable[cut],
                      boxes[:, cut])

    over_blocks(block, len(first), BLOCK)


def _block_fields(fields_t, st, first, basis, ok, placed, records, drawable, boxes):
    """A block's linear fields (records' rows 7-11), drawable cells and value boxes, its positions and planes
    written already (`placed`: the cells with a basis whose positions and planes are finite): ``grad f = sum_k
    (f_k - f_0) n_k / d_k`` over the sorted vertices `st` (4, c), the five fields at once, with `basis` the
    planes' normals over the heights."""
    c = len(ok)
    v = np.take(fields_t, st, axis=1)                                       # (5, 4, c) (take: 2x a fancy index)
    v0 = np.take(fields_t, first, axis=1)                                   # (5, c)
    d = v - v0[:, None]
    # The sum over k from zero, k = 0..3 in turn (einsum's order, which this replaces: the same bits, 2x faster).
    grad, term = np.zeros((5, 3, c)), np.empty((5, 3, c))
    for k in range(4):
        grad += np.multiply(d[:, k, None], basis[None, k], out=term)         # (5, 3, c)
    grad[:, :, ~ok] = 0.0
    grad32, v032 = grad.astype(np.float32), v0.astype(np.float32)
    for f in range(5):                                                      # (gradient, value at P0) per field
        for axis in range(3):
            records[:, 28 + 4 * f + axis] = grad32[f, axis]
        records[:, 31 + 4 * f] = v032[f]
    # Finite records: the positions and planes (`placed`), then the fields as stored (float32 can overflow).
    drawable[:] = placed & np.isfinite(grad32).all(axis=(0, 1)) & np.isfinite(v032).all(axis=0)
    # The boxes as min / max over the 4 vertices would reduce them, in turn: the same bits, 3x faster.
    s, g = v[0], v[1]
    np.minimum(np.minimum(np.minimum(s[0], s[1], out=boxes[0]), s[2], out=boxes[0]), s[3], out=boxes[0])
    np.maximum(np.maximum(np.maximum(s[0], s[1], out=boxes[1]), s[2], out=boxes[1]), s[3], out=boxes[1])
    np.minimum(np.minimum(np.minimum(g[0], g[1], out=boxes[2]), g[2], out=boxes[2]), g[3], out=boxes[2])
    np.maximum(np.maximum(np.maximum(g[0], g[1], out=boxes[3]), g[2], out=boxes[3]), g[3], out=boxes[3])


def _cell_block(points_t, fields_t, t, degenerate, origin, records, drawable, boxes, sorted_tets, perm, centroids,
                surfaces):
    """The records, boxes and drawable flags of a block of cells (t: (4, c) point indices); returns the block's
    gradient basis, its cells with a basis and those of them with finite positions and planes (what `_field_pass`
    reuses)."""
    c = t.shape[1]
    q = np.take(points_t, t, axis=1)                                        # (3, 4, c)
    e1, e2, e3 = q[:, 1] - q[:, 0], q[:, 2] - q[:, 0], q[:, 3] - q[:, 0]
    det = (e1[0] * (e2[1] * e3[2] - e2[2] * e3[1]) + e1[1] * (e2[2] * e3[0] - e2[0] * e3[2])
           + e1[2] * (e2[0] * e3[1] - e2[1] * e3[0]))
    flip = det < 0
    if flip.any():        # swap vertices 2 and 3: the faces' winding turns outward
        t = t.copy()
        t[2], t[3] = np.where(flip, t[3], t[2]), np.where(flip, t[2], t[3])
        q[:, 2], q[:, 3] = np.where(flip, q[:, 3], q[:, 2]), np.where(flip, q[:, 2], q[:, 3])
    st, order = _sort4(t)                                                   # (4, c) local vertex per sorted k
    sq = np.take(points_t, st, axis=1)                                      # (3, 4, c) in sorted order
    planes = np.empty((4, 4, c))                                            # (sorted k, n + w, cell)
    height = np.empty((4, c))
    ok = ~degenerate & (det != 0)
    for k, (i, j, l) in enumerate(_OTHERS):
        _, planes[k, 3], height[k], face_ok = _plane(sq[:, i], sq[:, j], sq[:, l], sq[:, k], n=planes[k, :3])
        ok &= face_ok
    basis = planes[:, :3] / np.where(ok, height, 1.0)[:, None]              # (4, 3, c)
    # Cast, then one column at a time: numpy's transposing copies are several times slower.
    q32, planes32 = q.astype(np.float32), planes.astype(np.float32)
    for j, d in np.ndindex(4, 3):                                           # P0..P3, local order
        records[:, 3 * j + d] = q32[d, j]
    # Face f (opposite local vertex f) at texel 3 + f: scattered through flat indices (1.6x a 2D fancy index).
    flat, texel = records.reshape(-1), np.arange(0, 48 * c, 48) + 12
    for k in range(4):
        at = texel + 4 * order[k]
        for j in range(4):
            flat[at + j] = planes32[k, j]
    placed = ok & np.isfinite(q32).all(axis=(0, 1)) & np.isfinite(planes32).all(axis=(0, 1))   # records[:, :28]
    _block_fields(fields_t, st, t[0], basis, ok, placed, records, drawable, boxes)
    if sorted_tets is not None:
        sorted_tets[:] = st.T
        perm[:] = order.T
        centroids[:] = ((q[:, 0] + q[:, 1] + q[:, 2] + q[:, 3]) / 4).T + origin
        # Face k's area is 3 V / height_k = |det| / (2 height_k).
        surfaces[:] = np.where(ok, 0.5 * np.abs(det) * (1.0 / np.where(ok, height, 1.0)).sum(axis=0), 0.0)
    return basis, ok, placed


def _bits(value: int) -> int:
    return max(int(value), 0).bit_length()


def _match_faces(sorted_tets, active, n_points, hashed: bool = False):
    """Faces shared by two active cells, by one sort of packed integer keys.

    Returns (arcs (q, 2) int64 the two faces ``4 * cell + sorted position``,
    (q, 2) their sorted positions, boundary (f,) the faces without a partner).
    A face is its three point indices x < y < z; where x, y - x, z - y and
    the face's own index fit in 64 bits together (meshes whose cells' point
    indices are near each other, as a reader writes them), the sorted keys
    are the match. Elsewhere the key is a hash of (x, y, z), and keys equal
    by the hash are checked against the indices. Three or more faces on one
    triangle (non-manifold) pair up consecutively, by face index.
    """
    cells = np.nonzero(active)[0]
    m = len(sorted_tets)
    # Point indices are >= 0: their int64 bits read as uint64 are the same numbers (no copy where all are active).
    st = (sorted_tets if len(cells) == m else sorted_tets[cells]).view(np.uint64)
    index_bits = _bits(4 * m - 1)
    # Mixed radix: x, y - x and z - y (every face's spreads are within its cell's) then the face index.
    span_y = int((st[:, 2] - st[:, 0]).max(initial=0)) + 1
    span_z = int((st[:, 3] - st[:, 1]).max(initial=0)) + 1
    exact = not hashed and _bits(n_points * span_y * span_z - 1) + index_bits <= 64
    u = np.uint64
    keys = np.empty((len(cells), 4), np.uint64)
    face_index = cells.astype(np.uint64) * u(4)
    full = None if exact or n_points ** 3 > 2 ** 64 else np.empty((m, 4), np.uint64)
    for k, (i, j, l) in enumerate(_OTHERS):
        x, y, z = st[:, i], st[:, j], st[:, l]
        if exact:
            key = (x * u(span_y) + (y - x)) * u(span_z) + (z - y)
        else:
            key = (x * u(n_points) + y) * u(n_points) + z        # exact where n^3 <= 2^64, else wraps
            if full is not None:
                full[cells, k] = key
            key = key * _MIX >> u(index_bits)
        keys[:, k] = (key << u(index_bits)) | (face_index + u(k))
    key = keys.reshape(-1)
    key.sort()                                       # in place, as the lines below: no fresh memory to fault in
    faces = (key & u((1 << index_bits) - 1)).view(np.int64)
    key >>= u(index_bits)
    same = key[1:] == key[:-1]
    if not exact:
        same = _confirm(same, faces, sorted_tets, full)
    first = np.nonzero(same)[0]
    pair = np.empty((2, len(first)), np.int64)
    np.take(faces, first, out=pair[0])
    np.take(faces[1:], first, out=pair[1])
    arcs = pair.T
    shared = np.zeros(len(faces), bool)
    shared[first] = shared[first + 1] = True
    boundary = faces[~shared]
    if not exact and 2 * index_bits <= 64:
        # Hash order is random: back to the cells' order, so that what gathers along the arcs
        # (neighbour slots, the adjacency's planes) reads memory in sequence.
        packed = np.sort((arcs[:, 0].astype(np.uint64) << u(index_bits)) | arcs[:, 1].astype(np.uint64))
        arcs = np.stack([(packed >> u(index_bits)).astype(np.int64),
                         (packed & u((1 << index_bits) - 1)).astype(np.int64)], axis=1)
        boundary = np.sort(boundary)
    return arcs, arcs & 3, boundary


def _face_points(sorted_tets, faces):
    """(f, 3) the sorted point indices of faces ``4 * cell + sorted position``."""
    return np.take_along_axis(sorted_tets[faces >> 2], _OTHERS[faces & 3], axis=1)


def _confirm(same, faces, sorted_tets, full):
    """Neighbours in hash order that are one face: the runs of equal hashes re-sorted by their points.

    A run of two is one face or two (a collision); a longer run (a collision
    beside a pair, or a non-manifold face) is sorted by (points, face index),
    which puts equal faces next to each other as the exact keys would.
    """
    run = np.concatenate([[False], same, [False]])
    starts = np.nonzero(run[1:] & ~run[:-1])[0]
    ends = np.nonzero(~run[1:] & run[:-1])[0] + 1               # runs of equal hashes: faces[starts:ends]
    long = ends - starts > 2
    if long.any():
        for s, e in zip(starts[long], ends[long]):          # rare: collisions and non-manifold faces
            tri = _face_points(sorted_tets, faces[s:e])
            order = np.lexsort((faces[s:e], tri[:, 2], tri[:, 1], tri[:, 0]))
            faces[s:e] = faces[s:e][order]
    confirmed = np.zeros_like(same)
    hit = np.nonzero(same)[0]
    if full is not None:      # the (x, y, z) key without the hash's wrap: equal keys, equal faces
        flat = full.reshape(-1)
        confirmed[hit] = flat[faces[hit]] == flat[faces[hit + 1]]
    else:
        confirmed[hit] = (_face_points(sorted_tets, faces[hit]) == _face_points(sorted_tets, faces[hit + 1])).all(axis=1)
    return confirmed


def _seam_pairs(boundary, sorted_tets, points_t):
    """Cells facing each other across a non-conforming seam: (a, b, (q, 2) the sorted face positions).

    Two boundary faces of different cells that share an edge (by position:
    seams often duplicate their points), lie in one plane with opposite
    outward normals and overlap (their third vertices on the same side of the
    edge) touch along the seam although no face is shared, e.g. where the two
    sides split the seam's quads along different diagonals. The adjacency
    needs an arc between them, or the order across the seam falls back to
    centroid distance (LOx post: 1.2e-4 max abs in 1d mode at 512x512).
    """
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2), np.int64))
    if len(boundary) < 2:
        return empty
    owner, k = boundary >> 2, boundary & 3
    verts = _face_points(sorted_tets, boundary)                                # (f, 3) point ids
    # Points by position (relative 1e-9 of the mesh's extent), only the boundary's.
    ids, inverse = np.unique(verts, return_inverse=True)
    p_ids = points_t[:, ids].T
    scale = float(np.abs(p_ids).max()) or 1.0
    rounded = np.round(p_ids / (scale * 1e-9)).astype(np.int64)
    # Equal positions, one id each, in lexicographic order (np.unique(axis=0)'s ids at a quarter of its time).
    by_position = np.lexsort(rounded.T[::-1])
    in_order = rounded[by_position]
    canon = np.empty(len(rounded), np.int64)
    canon[by_position] = np.cumsum(np.concatenate([[True], (in_order[1:] != in_order[:-1]).any(axis=1)])) - 1
    cv = canon[inverse.reshape(-1)].reshape(-1, 3)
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
    # Each boundary face's plane once; most pairs (neighbours across a boundary edge) fail the first test.
    planes = _instance_planes(points_t, sorted_tets[owner], k)
    keep = owner[fi] != owner[fj]
    keep[keep] = np.einsum("ij,ij->i", planes[fi[keep], :3], planes[fj[keep], :3]) < -1.0 + 1e-9
    fi, fj, ti, tj = fi[keep], fj[keep], ti[keep], tj[keep]
    pi = planes[fi]
    p = points_t.T
    vj = p[verts[fj]]                                                         # (q, 3, 3)
    coplanar = np.abs(np.einsum("qc,qvc->qv", pi[:, :3], vj) + pi[:, 3:]).max(axis=1) <= 1e-9 * scale
    # The shared edge (face i's two other vertices) and the two third vertices.
    vi = p[verts[fi]]
    rows = np.arange(len(fi))
    e0 = vi[rows, np.where(ti == 0, 1, 0)]
    e1 = vi[rows, np.where(ti == 2, 1, 2)]
    d = e1 - e0
    same_side = np.einsum("ij,ij->i", np.cross(d, vi[rows, ti] - e0), np.cross(d, vj[rows, tj] - e0)) > 0
    ok = coplanar & same_side
    if not ok.any():
        return empty
    # Face i's outward normal points into j's cell: the arc's plane is i's inward plane.
    pairs = np.unique(np.stack([owner[fi[ok]], owner[fj[ok]]], axis=1), axis=0, return_index=True)[1]
    sel = np.nonzero(ok)[0][pairs]
    return owner[fi[sel]], owner[fj[sel]], np.stack([k[fi[sel]], k[fj[sel]]], axis=1)
