"""Exact ray / tetrahedron segments (spec section 4) and linear fields inside cells.

This module is the reference that the GPU renderers are checked against, so
its first job is to be right, including for rays that hit shared faces, edges
and vertices exactly.

How a segment is found
----------------------
Every face of every tetrahedron gets a *canonical plane*, computed from the
face's three global point indices sorted ascending, ``a < b < c``::

    n = (p_b - p_a) x (p_c - p_a),   flipped so its first non-zero component is > 0
    h(l) = n . (o - p_a) + l n . d

The two cells that share a face therefore evaluate bit-identical ``h`` and
bit-identical crossing parameters ``l* = -h(0) / (n . d)``: where one cell's
segment ends, its neighbour's begins, to the last bit. A cell is the
intersection of the four closed half-spaces ``side_f * h_f >= 0``, where
``side_f = sign(n_f . (p_opposite - p_a))``; so ``l_in`` is the largest
crossing of an entering face (``side n.d > 0``), ``l_out`` the smallest crossing
of an exiting face, and ``l_in`` is clipped to ``l >= 0``.

A ray parallel to a face plane (``n . d == 0``) is inside that face's
half-space by the sign of ``h``; ``h == 0`` (the ray lies in the plane) counts
as the positive side of the canonical normal, so exactly one of the two cells
sharing the face claims the ray. Orienting every canonical normal
"lexicographically positive" makes that rule the same as moving the ray
origin by the infinitesimal ``(e, e^2, e^3)``: a consistent perturbation, so a
ray running exactly along an interior edge (where several face planes contain
it) is also claimed by exactly one of the cells around the edge, not zero or
two of them.

Only pairs (ray, cell) whose segment has ``l_out > l_in`` are kept; a ray that
only touches a cell in a point, edge or face gives nothing.

Finding candidate pairs
-----------------------
:func:`trace_camera` projects each cell onto the camera's pixel grid (after
clipping it at a near plane just in front of a perspective eye) and tests it
only against the pixels whose centres lie within :data:`PIXEL_MARGIN` pixels
of its projection, found row by row from the projected hull of its vertices.
A projection is exact but for rounding (a point projects onto pixel (i, j)
exactly when it lies on that pixel's ray), so the margin only has to cover
rounding. Cells that come within a hair of a perspective eye are tested
against every pixel. :func:`trace_segments` works for any rays and takes its
candidates from a ray / bounding-box test; it is slower and meant for tests
and odd ray sets. Both compute the segment of a candidate pair with the same
code, so for the same rays they give the same segments, bit for bit.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from .limits import check_trace_cost
from .mesh import TetMesh

# Face f of a cell is the face opposite its local vertex f.
_FACE_VERTS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]], dtype=np.int64)

# The 6 edges of a cell, as local vertex pairs (used to clip cells at the near plane).
_EDGES = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]], dtype=np.int64)

#: How far (in pixels) outside a cell's projection a pixel centre may lie and
#: still be tested against the cell. The projection is exact up to rounding,
#: which for ordinary cameras is some 1e-10 pixels or less; see _pixel_margin.
PIXEL_MARGIN = 0.05

#: Default number of (ray, cell) candidate pairs handled as one batch (their
#: segments are collected and sorted together). About 150 bytes per pair.
DEFAULT_CHUNK = 1 << 20

# Pairs evaluated by one call of the segment kernel: small enough that the
# gathered face rows (128-192 bytes per pair) stay in cache across the
# kernel's passes over them.
_KERNEL_BLOCK = 1 << 15


@dataclass
class RaySegments:
    """The segments that rays cut out of a mesh's cells.

    Attributes
    ----------
    ray : (k,) int64
        Index of the ray (the pixel ``j * width + i`` for :func:`trace_camera`).
    tet : (k,) int64
        Index of the cell in ``mesh.tets``.
    l_in, l_out : (k,) float64
        Ray parameters where the segment starts and ends, ``0 <= l_in < l_out``.
        They are world distances when the ray directions are unit vectors.
    n_rays : int
        Number of rays traced (rays that hit nothing have no entries).

    Notes
    -----
    Entries are sorted by ``ray``, then ``l_in`` (then ``tet``, so the order is
    fully determined).
    """

    ray: np.ndarray
    tet: np.ndarray
    l_in: np.ndarray
    l_out: np.ndarray
    n_rays: int

    def __len__(self) -> int:
        return len(self.ray)

    @property
    def length(self) -> np.ndarray:
        """Segment lengths ``l_out - l_in``, (k,) float64."""
        return self.l_out - self.l_in

    def offsets(self) -> np.ndarray:
        """Start of each ray's entries: ray ``r`` owns ``[offsets[r], offsets[r + 1])``.

        Returns
        -------
        (n_rays + 1,) int64
        """
        return np.searchsorted(self.ray, np.arange(self.n_rays + 1), side="left").astype(np.int64)


# ---------------------------------------------------------------------------
# Canonical face planes
# ---------------------------------------------------------------------------
class _FacePlanes:
    """The canonical plane of every face of every cell, as (m, 4) arrays.

    Attributes
    ----------
    nx, ny, nz : (m, 4) float64
        Canonical normal of face f of cell t (lexicographically positive).
    ax, ay, az : (m, 4) float64
        Its anchor, the point with the smallest global index on the face.
    side : (m, 4) float64
        +1 where the cell lies on the positive side of the normal, -1 otherwise
        (0 for a face whose orientation rounds to zero).
    active : (m,) bool
        Cells that take part: not flagged degenerate and with no face whose
        orientation rounds to zero (such a cell is flat in floating point).

    Notes
    -----
    The segment kernel works with the *inward* normals ``side * n``. Negation
    is exact in floating point and commutes with every rounding step of the
    dot products, so everything computed from ``side * n`` is exactly ``side``
    times what the canonical normal gives: the crossing ``-h/(n.d)`` is the
    same number for both cells of a face, as the module notes require.
    """

    def __init__(self, mesh: TetMesh):
        points = np.asarray(mesh.points, dtype=np.float64)
        tets = np.asarray(mesh.tets, dtype=np.int64)
        tri = np.sort(tets[:, _FACE_VERTS], axis=2)          # (m, 4, 3) sorted global ids
        pa, pb, pc = points[tri[..., 0]], points[tri[..., 1]], points[tri[..., 2]]
        e1 = pb - pa
        e2 = pc - pa
        # The cross product written out, so the operation order (and so the bits)
        # is fixed by this file and not by a library routine.
        nx = e1[..., 1] * e2[..., 2] - e1[..., 2] * e2[..., 1]
        ny = e1[..., 2] * e2[..., 0] - e1[..., 0] * e2[..., 2]
        nz = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
        # Lexicographic orientation (see the module notes): negation is exact,
        # so both cells of a face still see the same normal.
        flip = np.where(nx != 0, np.sign(nx), np.where(ny != 0, np.sign(ny), np.sign(nz)))
        flip[flip == 0] = 1.0
        nx, ny, nz = nx * flip, ny * flip, nz * flip
        opp = points[tets] - pa                               # opposite vertex of face f is vertex f
        orient = nx * opp[..., 0] + ny * opp[..., 1] + nz * opp[..., 2]
        self.nx, self.ny, self.nz = nx, ny, nz
        self.ax, self.ay, self.az = pa[..., 0], pa[..., 1], pa[..., 2]
        self.side = np.sign(orient)
        degenerate = np.asarray(mesh.degenerate, dtype=bool)
        self.active = ~degenerate & np.all(self.side != 0, axis=1)

    def inward(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Inward normals ``side * n`` (exact sign changes of the canonical ones)."""
        return self.side * self.nx, self.side * self.ny, self.side * self.nz

    def table(self, origin: np.ndarray | None = None) -> np.ndarray:
        """Per-cell rows for :func:`_segments`, packed so one gather fetches a cell.

        Parameters
        ----------
        origin : (3,) float64, optional
            A single ray origin shared by all rays (a perspective camera). The
            offsets ``h(0)`` then depend on the face only and are stored instead
            of the anchors.

        Returns
        -------
        (m, 16) float64 with ``origin`` (inward normal x, y, z, offset; 4 faces
        each), else (m, 24) (inward normal x, y, z, anchor x, y, z).
        """
        ix, iy, iz = self.inward()
        if origin is None:
            return np.concatenate([ix, iy, iz, self.ax, self.ay, self.az], axis=1)
        # Same operations, in the same order, as the per-pair offset in
        # _segments, so a shared origin gives bit-identical offsets either way.
        h0 = (ix * (origin[0] - self.ax) + iy * (origin[1] - self.ay)
              + iz * (origin[2] - self.az))
        return np.concatenate([ix, iy, iz, h0], axis=1)


def _segments(planes: _FacePlanes, table: np.ndarray, tet: np.ndarray, origin, direction: np.ndarray):
    """Exact segments of candidate (ray, cell) pairs.

    Parameters
    ----------
    planes : _FacePlanes
    table : (m, 16) or (m, 24) float64
        :meth:`_FacePlanes.table`; (m, 16) when all rays share one origin.
    tet : (K,) int64
        Cell of each pair.
    origin : (K, 3) float64 or None
        Ray origin of each pair; not used (may be None) with an (m, 16) table.
    direction : (K, 3) float64
        Ray direction of each pair.

    Returns
    -------
    keep : (K,) bool
        Pairs with a segment of positive length.
    l_in, l_out : (K,) float64
    """
    row = table[tet]
    shared_origin = table.shape[1] == 16
    dx, dy, dz = direction[:, 0], direction[:, 1], direction[:, 2]
    if not shared_origin:
        ox, oy, oz = origin[:, 0], origin[:, 1], origin[:, 2]
    # l_in starts at 0: that is the clip to l >= 0.
    l_in = np.zeros(len(tet))
    l_out = np.full(len(tet), np.inf)
    parallel_out = None
    for f in range(4):
        ix, iy, iz = row[:, f], row[:, 4 + f], row[:, 8 + f]
        if shared_origin:
            h0 = row[:, 12 + f]
        else:
            # Same operations, in the same order, as _FacePlanes.table.
            h0 = ix * (ox - row[:, 12 + f]) + iy * (oy - row[:, 16 + f]) + iz * (oz - row[:, 20 + f])
        # With inward normals the cell is {h0 + l slope >= 0 on all four faces}:
        # entering faces (slope > 0) bound l from below, exiting ones from above.
        slope = ix * dx + iy * dy + iz * dz
        with np.errstate(divide="ignore", invalid="ignore"):
            cross = -h0 / slope
        np.maximum(l_in, np.where(slope > 0, cross, 0.0), out=l_in)
        np.minimum(l_out, np.where(slope < 0, cross, np.inf), out=l_out)
        parallel = slope == 0
        if np.any(parallel):
            # A face parallel to the ray: the whole ray is on one side of it. A
            # ray in the plane (h0 == 0) belongs to the cell on the positive
            # side of the canonical normal, the one whose side is +1: the
            # exact tie rule.
            at = np.flatnonzero(parallel)
            out = ~((h0[at] > 0) | ((h0[at] == 0) & (planes.side[tet[at], f] > 0)))
            if parallel_out is None:
                parallel_out = np.zeros(len(tet), dtype=bool)
            parallel_out[at[out]] = True
    # -h0/slope is -0.0 for h0 == 0; adding 0.0 turns that into +0.0, so a
    # segment that starts at the origin reads 0.0.
    l_in += 0.0
    # A finite l_out always exists for a true tetrahedron; its absence means a
    # cell flat within rounding, which contributes nothing.
    keep = (l_out > l_in) & np.isfinite(l_out)
    if parallel_out is not None:
        keep &= ~parallel_out
    return keep, l_in, l_out


def _sort_segments(ray, tet, l_in, l_out):
    """Sort four parallel arrays by (ray, l_in, tet).

    Two fast passes (an unstable sort on ``l_in``, then a stable one on
    ``ray``) give the (ray, l_in) order; only if some ray has two entries with
    equal ``l_in`` (rare) does a full three-key sort settle their order by
    ``tet``, so the result never depends on the order of the input.
    """
    if len(ray) == 0:
        return ray, tet, l_in, l_out
    order = np.argsort(l_in)
    span = int(ray.max() - ray.min())
    key = ray[order] - ray.min()
    # 16-bit keys get numpy's radix sort.
    key = key.astype(np.uint16) if span < 1 << 16 else key
    order = order[np.argsort(key, kind="stable")]
    r, l = ray[order], l_in[order]
    if np.any((r[1:] == r[:-1]) & (l[1:] == l[:-1])):
        order = np.lexsort((tet, l_in, ray))
    return ray[order], tet[order], l_in[order], l_out[order]


def _concat(parts: list, n_rays: int) -> RaySegments:
    """Join per-batch results that are each sorted and cover increasing ray ranges.

    ``parts`` is emptied while copying, so the batches are freed one by one and
    the peak memory is the result plus one batch, not twice the result.
    """
    total = sum(len(p[0]) for p in parts)
    out = (np.empty(total, np.int64), np.empty(total, np.int64),
           np.empty(total, np.float64), np.empty(total, np.float64))
    at = 0
    parts.reverse()
    while parts:
        part = parts.pop()
        k = len(part[0])
        for dst, src in zip(out, part):
            dst[at:at + k] = src
        at += k
    return RaySegments(*out, n_rays=n_rays)


def _mesh_scale(points: np.ndarray) -> float:
    """Bounding-box diagonal of the points (1 for an empty or single-point mesh)."""
    if len(points) == 0:
        return 1.0
    diag = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    return diag if diag > 0 else 1.0


# ---------------------------------------------------------------------------
# Arbitrary rays
# ---------------------------------------------------------------------------
def trace_segments(mesh: TetMesh, origins, directions, *, chunk: int = DEFAULT_CHUNK) -> RaySegments:
    """Segments of arbitrary rays through the non-degenerate cells of a mesh.

    Candidate pairs come from a ray / cell-bounding-box test (every cell is
    tested against every ray, in blocks), so this is meant for tests and small
    ray sets; use :func:`trace_camera` for images.

    Parameters
    ----------
    mesh : TetMesh
    origins, directions : (r, 3) array_like of float
        Rays ``o + l d``, ``l >= 0``. Directions are used as given (not
        normalized), so ``l`` is a world distance only for unit directions.
    chunk : int, optional
        Number of (ray, cell) pairs processed at once; bounds the memory used.

    Returns
    -------
    RaySegments
    """
    origins = np.ascontiguousarray(origins, dtype=np.float64).reshape(-1, 3)
    directions = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3)
    if origins.shape != directions.shape:
        raise ValueError(f"origins {origins.shape} and directions {directions.shape} differ in shape")
    n_rays = len(origins)
    planes = _FacePlanes(mesh)
    cells = np.flatnonzero(planes.active)
    if len(cells) == 0 or n_rays == 0:
        return _concat([], n_rays)
    table = planes.table()
    points = np.asarray(mesh.points, dtype=np.float64)
    corners = points[np.asarray(mesh.tets, dtype=np.int64)[cells]]
    # Pad the boxes so rounding in the slab test can only add candidates; the
    # exact test decides anyway.
    pad = 1e-9 * (_mesh_scale(points) + float(np.max(np.abs(points))))
    lo = corners.min(axis=1) - pad
    hi = corners.max(axis=1) + pad

    parts = []
    block = max(1, chunk // len(cells))
    for r0 in range(0, n_rays, block):
        o = origins[r0:r0 + block]
        d = directions[r0:r0 + block]
        t_near = np.zeros((len(o), len(cells)))
        t_far = np.full((len(o), len(cells)), np.inf)
        for axis in range(3):
            oa = o[:, axis:axis + 1]
            da = d[:, axis:axis + 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                ta = (lo[None, :, axis] - oa) / da
                tb = (hi[None, :, axis] - oa) / da
            # A ray parallel to this slab is inside it for every l, or for none.
            still = da == 0
            inside = (oa >= lo[None, :, axis]) & (oa <= hi[None, :, axis])
            ta = np.where(still, np.where(inside, -np.inf, np.inf), ta)
            tb = np.where(still, np.where(inside, np.inf, -np.inf), tb)
            np.maximum(t_near, np.minimum(ta, tb), out=t_near)
            np.minimum(t_far, np.maximum(ta, tb), out=t_far)
        ray_local, cell_local = np.nonzero(t_far >= t_near)
        del t_near, t_far
        block_parts = []
        for p0 in range(0, len(ray_local), _KERNEL_BLOCK):
            rl = ray_local[p0:p0 + _KERNEL_BLOCK]
            tet = cells[cell_local[p0:p0 + _KERNEL_BLOCK]]
            keep, l_in, l_out = _segments(planes, table, tet, o[rl], d[rl])
            block_parts.append((rl[keep] + r0, tet[keep], l_in[keep], l_out[keep]))
        # Each block covers a ray range of its own, so sorting per block is enough.
        if block_parts:
            parts.append(_sort_segments(*[np.concatenate(c) for c in zip(*block_parts)]))
    return _concat(parts, n_rays)


# ---------------------------------------------------------------------------
# Camera rays with projection binning
# ---------------------------------------------------------------------------
def _project_cells(mesh: TetMesh, camera, cells: np.ndarray):
    """Project cells onto the pixel grid.

    Pixel coordinates are continuous, with the centre of pixel (i, j) at
    exactly (i, j): ``fi = (x + 1) width / 2 - 0.5``, ``fj = (1 - y) height / 2 - 0.5``
    for NDC ``(x, y)``. The projection of a point is exact up to rounding: a
    point projects to ``(i, j)`` exactly when it lies on that pixel's ray.

    Returns
    -------
    fi, fj : (c, 4) float64
        Projected vertices (NaN where a vertex is not in front of the near plane).
    lo_i, hi_i, lo_j, hi_j : (c,) float64
        Bounding box of the projection of the part of the cell a ray can reach.
    polygon : (c,) bool
        Cells whose reachable part projects to the hull of the 4 vertices
        (all of an orthographic view; cells wholly in front of the near plane
        of a perspective view). For the others only the box is known.
    everywhere : (c,) bool
        Cells so close to a perspective eye that they are tested against every
        pixel.
    behind : (c,) bool
        Cells no ray can reach.
    """
    width, height = camera.width, camera.height
    forward, right, up_ = camera.basis()
    points = np.asarray(mesh.points, dtype=np.float64)
    rel = points[np.asarray(mesh.tets, dtype=np.int64)[cells]] - camera.position   # (c, 4, 3)
    depth = rel @ forward
    cx = rel @ right
    cy = rel @ up_
    scale = _mesh_scale(points)
    n = len(cells)
    ndc_x, ndc_y = camera.ndc_shift   # a lens shift: pixel NDC = the ray's NDC - this
    if camera.is_ortho:
        # Orthographic rays start on the camera plane and go forward: a cell
        # wholly behind that plane cannot be hit. The projection is affine, so
        # the hull of the projected vertices holds the whole cell's image.
        x = cx / (camera.ortho_height * camera.aspect / 2.0) - ndc_x
        y = cy / (camera.ortho_height / 2.0) - ndc_y
        behind = depth.max(axis=1) < -1e-9 * scale
        polygon = ~behind
        everywhere = np.zeros(n, dtype=bool)
        box_x, box_y = x, y
    else:
        # Perspective: clip each cell at a near plane z = z_near in front of the
        # eye and project what is left (the vertices in front and the edges'
        # crossings of the plane). The part nearer than z_near can only be
        # reached by an on-screen ray within r_near of the eye (|d.forward| >=
        # 1 / sqrt(1 + (t aspect)^2 + t^2) on screen), so a cell that comes that
        # close to the eye is tested against every pixel instead.
        t = camera.tan_half_fov()
        ta = t * camera.aspect
        z_near = 1e-6 * scale
        reach_x, reach_y = ta * (1.0 + abs(ndc_x)), t * (1.0 + abs(ndc_y))   # the widest on-screen ray
        r_near = z_near * np.sqrt(1.0 + reach_x * reach_x + reach_y * reach_y)
        reach = 1.01 * r_near + 1e-9 * scale
        everywhere = np.all((rel.min(axis=1) - reach <= 0.0) & (rel.max(axis=1) + reach >= 0.0), axis=1)
        front = depth >= z_near                                # (c, 4)
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(front, cx / (depth * ta) - ndc_x, np.nan)
            y = np.where(front, cy / (depth * t) - ndc_y, np.nan)
            za, zb = depth[:, _EDGES[:, 0]], depth[:, _EDGES[:, 1]]
            crosses = front[:, _EDGES[:, 0]] != front[:, _EDGES[:, 1]]
            w = (za - z_near) / (za - zb)
            ex = cx[:, _EDGES[:, 0]] + w * (cx[:, _EDGES[:, 1]] - cx[:, _EDGES[:, 0]])
            ey = cy[:, _EDGES[:, 0]] + w * (cy[:, _EDGES[:, 1]] - cy[:, _EDGES[:, 0]])
            ex = np.where(crosses, ex / (z_near * ta) - ndc_x, np.nan)
            ey = np.where(crosses, ey / (z_near * t) - ndc_y, np.nan)
        behind = ~np.any(front, axis=1)
        polygon = np.all(front, axis=1) & ~everywhere
        # Rows that are all NaN (cells wholly behind) get a dummy 0 so the
        # NaN-aware reductions stay quiet; `behind` discards them anyway.
        box_x = np.where(behind[:, None], 0.0, np.concatenate([x, ex], axis=1))
        box_y = np.where(behind[:, None], 0.0, np.concatenate([y, ey], axis=1))
    fi = (x + 1.0) * (width / 2.0) - 0.5
    fj = (1.0 - y) * (height / 2.0) - 0.5
    lo_i = (np.nanmin(box_x, axis=1) + 1.0) * (width / 2.0) - 0.5
    hi_i = (np.nanmax(box_x, axis=1) + 1.0) * (width / 2.0) - 0.5
    lo_j = (1.0 - np.nanmax(box_y, axis=1)) * (height / 2.0) - 0.5
    hi_j = (1.0 - np.nanmin(box_y, axis=1)) * (height / 2.0) - 0.5
    return fi, fj, lo_i, hi_i, lo_j, hi_j, polygon, everywhere & ~polygon, behind & ~everywhere


def _pixel_margin(camera, points: np.ndarray) -> float:
    """Pixels a cell's projected outline is widened by before pixels are picked.

    The projection of a point and the ray of the pixel it falls on agree up to
    rounding of the camera frame and of the coordinates. :data:`PIXEL_MARGIN`
    covers that with a wide safety factor for ordinary cameras; the second
    term grows for the extreme ones (a tiny field of view or view height, or
    coordinates far from the origin) where those rounding errors grow.
    """
    eps = np.finfo(np.float64).eps
    extent = _mesh_scale(points) + float(np.max(np.abs(points))) + float(np.max(np.abs(camera.position)))
    if camera.is_ortho:
        growth = extent / camera.ortho_height
    else:
        growth = 1.0 / (camera.tan_half_fov() * min(camera.aspect, 1.0))
    return PIXEL_MARGIN + 1e3 * eps * max(camera.width, camera.height) * (1.0 + growth)


def _row_spans(fi: np.ndarray, fj: np.ndarray, row: np.ndarray, margin: float):
    """Column range of the pixels of one row near a cell's projected polygon.

    For each (cell, row) element, the x-extent of the projected hull of the
    cell's 4 vertices over the band ``row - margin <= y <= row + margin``: the
    hull's extent over a band of y is reached on the band's two edges or at a
    vertex inside the band, and the hull's extent on a horizontal line is
    reached on one of the 6 segments between vertices (its edges are among them).

    Parameters
    ----------
    fi, fj : (e, 4) float64
        Projected vertices of the element's cell, in pixel coordinates.
    row : (e,) int64
    margin : float

    Returns
    -------
    x_lo, x_hi : (e,) float64
    """
    # Column by column (1-D arrays): numpy reduces short rows slowly.
    xs = [np.ascontiguousarray(fi[:, v]) for v in range(4)]
    ys = [np.ascontiguousarray(fj[:, v]) for v in range(4)]
    y_min = np.minimum(np.minimum(ys[0], ys[1]), np.minimum(ys[2], ys[3]))
    y_max = np.maximum(np.maximum(ys[0], ys[1]), np.maximum(ys[2], ys[3]))
    y0 = np.clip(row - margin, y_min, y_max)
    y1 = np.clip(row + margin, y_min, y_max)
    x_lo = np.full(len(row), np.inf)
    x_hi = np.full(len(row), -np.inf)
    for x, y in zip(xs, ys):
        inside = (y >= y0) & (y <= y1)
        np.minimum(x_lo, np.where(inside, x, np.inf), out=x_lo)
        np.maximum(x_hi, np.where(inside, x, -np.inf), out=x_hi)
    for a, b in _EDGES:
        xa, xb, ya, yb = xs[a], xs[b], ys[a], ys[b]
        low, high = np.minimum(ya, yb), np.maximum(ya, yb)
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = (xb - xa) / (yb - ya)
        for y in (y0, y1):
            # Horizontal segments are skipped: their end points are vertices
            # at this y, which the vertex term above already counts.
            on = (low <= y) & (y <= high) & (ya != yb)
            with np.errstate(invalid="ignore"):  # inf slopes of horizontal edges, masked by `on`
                x = xa + (y - ya) * slope
            np.minimum(x_lo, np.where(on, x, np.inf), out=x_lo)
            np.maximum(x_hi, np.where(on, x, -np.inf), out=x_hi)
    return x_lo, x_hi


def _candidate_spans(mesh: TetMesh, camera, cells: np.ndarray):
    """The pixels each cell must be tested against, as runs of columns per row.

    Returns
    -------
    cell, row, col0, col1 : (e,) int64
        Cell ``cell`` (an index into ``mesh.tets``) must be tested against the
        pixels ``col0..col1`` (inclusive) of row ``row``. Sorted by row.
    """
    width, height = camera.width, camera.height
    fi, fj, lo_i, hi_i, lo_j, hi_j, polygon, everywhere, behind = _project_cells(mesh, camera, cells)
    margin = _pixel_margin(camera, np.asarray(mesh.points, dtype=np.float64))

    # Rows of each cell. Clip before converting: projections of cells near the
    # eye can be huge.
    j0 = np.ceil(np.clip(lo_j - margin, -1.0, height)).astype(np.int64)
    j1 = np.floor(np.clip(hi_j + margin, -1.0, height)).astype(np.int64)
    j0, j1 = np.maximum(j0, 0), np.minimum(j1, height - 1)
    j0[everywhere], j1[everywhere] = 0, height - 1
    j1[behind] = -1
    n_rows = np.maximum(j1 - j0 + 1, 0)

    owner = np.repeat(np.arange(len(cells)), n_rows)
    first = np.cumsum(n_rows) - n_rows
    row = j0[owner] + (np.arange(len(owner)) - first[owner])
    x_lo, x_hi = lo_i[owner], hi_i[owner]
    poly = np.flatnonzero(polygon[owner])
    if len(poly):
        x_lo[poly], x_hi[poly] = _row_spans(fi[owner[poly]], fj[owner[poly]], row[poly], margin)
    col0 = np.ceil(np.clip(x_lo - margin, -1.0, width)).astype(np.int64)
    col1 = np.floor(np.clip(x_hi + margin, -1.0, width)).astype(np.int64)
    col0, col1 = np.maximum(col0, 0), np.minimum(col1, width - 1)
    full = everywhere[owner]
    col0[full], col1[full] = 0, width - 1
    keep = col0 <= col1
    order = np.argsort(row[keep], kind="stable")
    return (cells[owner[keep]][order], row[keep][order], col0[keep][order], col1[keep][order])


def trace_camera(mesh: TetMesh, camera, *, chunk: int = DEFAULT_CHUNK) -> RaySegments:
    """Segments of every pixel ray of a camera through a mesh.

    The rays are those of :meth:`Camera.rays` (ray index ``j * width + i``).
    Each cell is tested only against the pixels whose centres lie within a
    small margin of its projection, and the segments equal, bit for bit, those
    :func:`trace_segments` gives for the same rays.

    Parameters
    ----------
    mesh : TetMesh
    camera : Camera
    chunk : int, optional
        Number of (ray, cell) candidate pairs processed at once; bounds the
        memory used (roughly 150 bytes per pair) besides the result itself.

    Returns
    -------
    RaySegments
        With ``n_rays = width * height``.

    Examples
    --------
    >>> segs = trace_camera(mesh, load_camera("view.json"))    # doctest: +SKIP
    >>> image_depth = np.bincount(segs.ray, segs.length, minlength=segs.n_rays)  # doctest: +SKIP
    """
    width, height = camera.width, camera.height
    n_rays = width * height
    origins, directions = camera.rays()
    planes = _FacePlanes(mesh)
    cells = np.flatnonzero(planes.active)
    if len(cells) == 0:
        return _concat([], n_rays)
    cell, row, col0, col1 = _candidate_spans(mesh, camera, cells)
    n_cols = col1 - col0 + 1
    # A perspective camera has one origin: the face offsets h(0) are per face,
    # not per pair, and are computed once.
    table = planes.table(None if camera.is_ortho else camera.position)

    # Cut the image into bands of whole rows holding about `chunk` pairs. A
    # band's segments are sorted on their own, and bands come in ray order, so
    # the result needs no global sort.
    per_row = np.bincount(row, weights=n_cols, minlength=height)
    bands, start, acc = [], 0, 0.0
    for r in range(height):
        if acc > 0 and acc + per_row[r] > chunk:
            bands.append((start, r))
            start, acc = r, 0.0
        acc += per_row[r]
    bands.append((start, height))
    bounds = np.searchsorted(row, [b for b, _ in bands] + [height], side="left")

    # The number of candidate pairs bounds the number of segments. The result
    # arrays are allocated at that size up front (pages never written cost no
    # memory), filled band by band, and shrunk in place at the end, so the
    # peak memory is the result plus one band, not twice the result.
    bound = int(n_cols.sum())
    check_trace_cost(bound)
    out = (np.empty(bound, np.int64), np.empty(bound, np.int64),
           np.empty(bound, np.float64), np.empty(bound, np.float64))
    filled = 0
    for e0, e1 in zip(bounds[:-1], bounds[1:]):
        if e1 == e0:
            continue
        # Every (pixel, cell) pair of the band's runs, run by run.
        counts = n_cols[e0:e1]
        run = np.repeat(np.arange(e1 - e0), counts)
        start = np.cumsum(counts) - counts
        ray = (row[e0:e1] * width + col0[e0:e1])[run] + (np.arange(len(run)) - start[run])
        tet = cell[e0:e1][run]
        del run, start
        band_parts = []
        for q0 in range(0, len(ray), _KERNEL_BLOCK):
            r = ray[q0:q0 + _KERNEL_BLOCK]
            t = tet[q0:q0 + _KERNEL_BLOCK]
            keep, l_in, l_out = _segments(planes, table, t, origins[r] if camera.is_ortho else None,
                                          directions[r])
            band_parts.append((r[keep], t[keep], l_in[keep], l_out[keep]))
        band = _sort_segments(*[np.concatenate(c) for c in zip(*band_parts)])
        del band_parts
        k = len(band[0])
        for dst, src in zip(out, band):
            dst[filled:filled + k] = src
        filled += k
    for arr in out:
        arr.resize(filled, refcheck=False)
    return RaySegments(*out, n_rays=n_rays)


# ---------------------------------------------------------------------------
# Linear fields inside cells
# ---------------------------------------------------------------------------
class TetInterpolator:
    """Barycentric (linear) interpolation of a mesh's point fields inside cells.

    The inverse affine map of every cell is computed once, at construction;
    evaluation is then a few vectorized products.

    Parameters
    ----------
    mesh : TetMesh

    Attributes
    ----------
    inverse : (m, 3, 3) float64
        Maps ``x - p0`` to the barycentric coordinates ``(b1, b2, b3)`` of cell
        vertices 1..3 (``b0 = 1 - b1 - b2 - b3``). NaN for cells whose edge
        matrix is singular or that are flagged degenerate.

    Examples
    --------
    >>> interp = TetInterpolator(mesh)                     # doctest: +SKIP
    >>> s, g, grad = interp(tet, points)                   # doctest: +SKIP
    """

    def __init__(self, mesh: TetMesh):
        # The arrays it was built from, to validate the cache below; the mesh
        # itself is not kept, so the cache does not keep meshes alive.
        self._sources = _mesh_arrays(mesh)
        points = np.asarray(mesh.points, dtype=np.float64)
        tets = np.asarray(mesh.tets, dtype=np.int64)
        self.tets = tets
        self.origin = points[tets[:, 0]]
        # Columns are the edges p1-p0, p2-p0, p3-p0: x - p0 = E b.
        edges = np.transpose(points[tets[:, 1:]] - self.origin[:, None, :], (0, 2, 1))
        self.inverse = np.full((len(tets), 3, 3), np.nan)
        det = np.linalg.det(edges) if len(tets) else np.zeros(0)
        ok = np.isfinite(det) & (det != 0) & ~np.asarray(mesh.degenerate, dtype=bool)
        if np.any(ok):
            self.inverse[ok] = np.linalg.inv(edges[ok])
        self.scalar = np.asarray(mesh.scalar, dtype=np.float64)
        self.gmag = np.asarray(mesh.gmag, dtype=np.float64)
        self.gradient = np.asarray(mesh.gradient, dtype=np.float64)

    def barycentric(self, tet, x) -> np.ndarray:
        """Barycentric coordinates of points in cells.

        Parameters
        ----------
        tet : (k,) int
        x : (k, 3) float

        Returns
        -------
        (k, 4) float64, summing to 1; all in [0, 1] when ``x`` is inside ``tet``.
        """
        tet = np.asarray(tet, dtype=np.int64).reshape(-1)
        x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
        rel = x - self.origin[tet]
        b123 = np.einsum("kij,kj->ki", self.inverse[tet], rel)
        return np.concatenate([1.0 - b123.sum(axis=1, keepdims=True), b123], axis=1)

    def __call__(self, tet, x):
        """Interpolate ``s``, ``g`` and the per-vertex gradient at points.

        Parameters
        ----------
        tet : (k,) int
            Cell of each point.
        x : (k, 3) float
            The points (normally inside their cells; outside, the cell's linear
            functions are extrapolated).

        Returns
        -------
        s : (k,) float64
        g : (k,) float64
        grad : (k, 3) float64
        """
        tet = np.asarray(tet, dtype=np.int64).reshape(-1)
        bary = self.barycentric(tet, x)
        verts = self.tets[tet]
        s = np.einsum("ki,ki->k", bary, self.scalar[verts])
        g = np.einsum("ki,ki->k", bary, self.gmag[verts])
        grad = np.einsum("ki,kic->kc", bary, self.gradient[verts])
        return s, g, grad


def _mesh_arrays(mesh: TetMesh) -> tuple:
    return (mesh.points, mesh.tets, mesh.scalar, mesh.gmag, mesh.gradient, mesh.degenerate)


# One interpolator per live mesh. TetMesh is an unhashable dataclass, so the
# cache is keyed by id() and checked against a weak reference and the identity
# of the arrays it was built from (assigning a new mesh.scalar, say, rebuilds it).
_INTERPOLATORS: dict[int, tuple[weakref.ref, TetInterpolator]] = {}


def _interpolator_for(mesh: TetMesh) -> TetInterpolator:
    entry = _INTERPOLATORS.get(id(mesh))
    if entry is not None:
        ref, interp = entry
        if ref() is mesh and all(a is b for a, b in zip(interp._sources, _mesh_arrays(mesh))):
            return interp
    interp = TetInterpolator(mesh)
    key = id(mesh)
    _INTERPOLATORS[key] = (weakref.ref(mesh, lambda _ref, key=key: _INTERPOLATORS.pop(key, None)),
                           interp)
    return interp


def point_fields(mesh: TetMesh, tet, x):
    """Linear interpolants of ``s``, ``g`` and ``grad_v`` inside cells.

    Uses a :class:`TetInterpolator` cached per mesh, so repeated calls do not
    recompute the cells' inverse maps. The cache assumes the mesh's arrays are
    not modified in place.

    Parameters
    ----------
    mesh : TetMesh
    tet : (k,) int
        Cell of each point.
    x : (k, 3) float
        Points, normally inside their cells.

    Returns
    -------
    s : (k,) float64
        Barycentric interpolant of ``mesh.scalar``.
    g : (k,) float64
        Barycentric interpolant of ``mesh.gmag``.
    grad : (k, 3) float64
        Barycentric interpolant of ``mesh.gradient`` (not normalized).
    """
    return _interpolator_for(mesh)(tet, x)
