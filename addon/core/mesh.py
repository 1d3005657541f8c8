"""Tetrahedral meshes with a point scalar and its gradient (spec section 1).

`build_mesh` is the single place where raw arrays become a `TetMesh`: every
reader (VTK files, PLOT3D, synthetic grids in tests) goes through it, so the
validation, the degeneracy test and the gradient recipe are the same for all.
Everything here is numpy only and vectorized over cells.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import MeshError

#: Relative volume threshold of the spec: a tet is degenerate when
#: ``|V| <= DEGENERATE_REL * L**3`` with ``L`` the bounding-box diagonal.
DEGENERATE_REL = 1e-12


@dataclass
class TetMesh:
    """A tetrahedral mesh ready to render.

    Attributes
    ----------
    points : (n, 3) float64
    tets : (m, 4) int64 point indices
    scalar : (n,) float64, the point scalar ``s``
    scalar_name : str
    gradient : (n, 3) float64, volume-weighted per-vertex gradient ``grad_v``
    gmag : (n,) float64, gradient magnitude ``g`` (``|grad_v|`` or a named array)
    degenerate : (m,) bool, cells with ``|V| <= 1e-12 L^3``; they are never rendered
    notes : list of str, what the import did (cells split, cell data averaged, ...)
    """

    points: np.ndarray
    tets: np.ndarray
    scalar: np.ndarray
    scalar_name: str
    gradient: np.ndarray
    gmag: np.ndarray
    degenerate: np.ndarray
    notes: list = field(default_factory=list)

    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def n_tets(self) -> int:
        return len(self.tets)

    @property
    def n_degenerate(self) -> int:
        """Number of degenerate tetrahedra (they are kept but never rendered)."""
        return int(np.count_nonzero(self.degenerate))

    @property
    def live_tets(self) -> np.ndarray:
        """(k, 4) int64, the non-degenerate tetrahedra, the ones a renderer draws."""
        return self.tets[~self.degenerate]

    @property
    def bbox_diagonal(self) -> float:
        """Length ``L`` of the bounding-box diagonal of `points`."""
        return bbox_diagonal(self.points)


# --------------------------------------------------------------------------
# Geometry kernels (pure functions, usable without a TetMesh)
# --------------------------------------------------------------------------

def bbox_diagonal(points: np.ndarray) -> float:
    """Length of the diagonal of the axis-aligned bounding box.

    Parameters
    ----------
    points : (n, 3) array_like

    Returns
    -------
    float
        0.0 for an empty point set.
    """
    points = np.asarray(points, dtype=np.float64)
    if len(points) == 0:
        return 0.0
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def _edges(points: np.ndarray, tets: np.ndarray):
    """Edge vectors ``p1-p0, p2-p0, p3-p0`` of every tet, each (m, 3)."""
    p0 = points[tets[:, 0]]
    return points[tets[:, 1]] - p0, points[tets[:, 2]] - p0, points[tets[:, 3]] - p0


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of two (m, 3) arrays: np.cross's products and differences in its order (the same
    bits), without its broadcasting copies (4x faster on a million rows)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    np.subtract(a1 * b2, a2 * b1, out=out[:, 0])
    np.subtract(a2 * b0, a0 * b2, out=out[:, 1])
    np.subtract(a0 * b1, a1 * b0, out=out[:, 2])
    return out


def signed_volumes(points: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Signed volume of every tetrahedron.

    ``V = ((p1 - p0) x (p2 - p0)) . (p3 - p0) / 6``, so a tet whose fourth
    vertex lies on the side of the right-handed normal of (p0, p1, p2) is
    positive.

    Parameters
    ----------
    points : (n, 3) float array
    tets : (m, 4) int array

    Returns
    -------
    (m,) float64
    """
    return _volumes(*_edges(np.asarray(points, dtype=np.float64), np.asarray(tets)))


def _volumes(e1, e2, e3) -> np.ndarray:
    # Readers split cells before the finiteness checks, which refuse NaN or inf coordinates by name
    # (`from_arrays`): their volumes are NaN then, without a warning on stderr.
    with np.errstate(over="ignore", invalid="ignore"):
        return np.einsum("ij,ij->i", _cross(e1, e2), e3) / 6.0


def degenerate_mask(points: np.ndarray, tets: np.ndarray, volumes=None) -> np.ndarray:
    """Which tets are degenerate: ``|V| <= 1e-12 * L**3`` (spec section 1).

    Parameters
    ----------
    points : (n, 3) float array
    tets : (m, 4) int array
    volumes : (m,) float array, optional
        Signed volumes if already computed.

    Returns
    -------
    (m,) bool
    """
    if volumes is None:
        volumes = signed_volumes(points, tets)
    limit = DEGENERATE_REL * bbox_diagonal(points) ** 3
    return np.abs(volumes) <= limit


class _CellBasis:
    """What the cell gradients of any field on one set of cells need: the cross products of their edges.

    `gradients` is the closed form of `cell_gradients`, in its order of
    operations, so a basis kept for a time series' next step gives that
    step's gradients bit for bit.
    """

    def __init__(self, points, tets, degenerate=None, edges=None):
        points = np.asarray(points, dtype=np.float64)
        self.tets = np.asarray(tets)
        e1, e2, e3 = _edges(points, self.tets) if edges is None else edges
        self.c23, self.c31, self.c12 = _cross(e2, e3), _cross(e3, e1), _cross(e1, e2)
        det = np.einsum("ij,ij->i", e1, self.c23)
        self.skip = det == 0.0 if degenerate is None else (np.asarray(degenerate, bool) | (det == 0.0))
        self.safe = np.where(self.skip, 1.0, det)[:, None]

    def gradients(self, scalar) -> np.ndarray:
        scalar = np.asarray(scalar, dtype=np.float64)
        t = self.tets
        s0 = scalar[t[:, 0]]
        num = (scalar[t[:, 1]] - s0)[:, None] * self.c23
        num += (scalar[t[:, 2]] - s0)[:, None] * self.c31
        num += (scalar[t[:, 3]] - s0)[:, None] * self.c12
        num /= self.safe
        num[self.skip] = 0.0
        return num


class _VertexWeights:
    """What `vertex_gradients` needs of the cells alone: their weights and each vertex's sum of them."""

    def __init__(self, n_points, tets, volumes, degenerate=None):
        self.weight = np.abs(np.asarray(volumes, dtype=np.float64))
        if degenerate is not None:
            self.weight = np.where(degenerate, 0.0, self.weight)
        self.n_points = n_points
        self.idx = np.asarray(tets).ravel()
        # Each cell contributes to its 4 vertices: the per-cell weight 4x, in tets.ravel()'s (row-major) order.
        self.den = np.bincount(self.idx, weights=np.repeat(self.weight, 4), minlength=n_points)
        self.used = self.den > 0

    def average(self, cell_grad) -> np.ndarray:
        out = np.zeros((self.n_points, 3), dtype=np.float64)
        for k in range(3):  # 3 components, not a loop over cells
            num = np.bincount(self.idx, weights=np.repeat(self.weight * cell_grad[:, k], 4),
                              minlength=self.n_points)
            np.divide(num, self.den, out=out[:, k], where=self.used)
        return out


def cell_gradients(points: np.ndarray, tets: np.ndarray, scalar: np.ndarray,
                   degenerate=None) -> np.ndarray:
    """Constant gradient of the linear interpolant of `scalar` in every tet.

    With edge vectors ``e_k = p_k - p0`` and value differences
    ``d_k = s_k - s0`` the gradient solves ``e_k . grad = d_k``; its closed
    form is ``(d1 (e2 x e3) + d2 (e3 x e1) + d3 (e1 x e2)) / det`` with
    ``det = e1 . (e2 x e3) = 6 V``. Working on edge vectors (not absolute
    coordinates) keeps the result accurate far from the origin.

    Parameters
    ----------
    points : (n, 3) float array
    tets : (m, 4) int array
    scalar : (n,) float array
    degenerate : (m,) bool array, optional
        Cells whose gradient is set to 0 instead of being divided by a
        (near) zero determinant. Default: cells with an exactly zero
        determinant only.

    Returns
    -------
    (m, 3) float64
    """
    return _CellBasis(points, tets, degenerate).gradients(scalar)


def vertex_gradients(n_points: int, tets: np.ndarray, cell_grad: np.ndarray,
                     volumes: np.ndarray, degenerate=None) -> np.ndarray:
    """Volume-weighted average of the incident cells' gradients (spec section 1).

    ``grad_v = sum_t |V_t| grad_t / sum_t |V_t|`` over the non-degenerate
    tets ``t`` that use vertex ``v``; a vertex with no such tet gets 0.
    The sums are `np.bincount` scatters, one per component, which is far
    faster than `np.add.at` on millions of cells.

    Parameters
    ----------
    n_points : int
    tets : (m, 4) int array
    cell_grad : (m, 3) float array
    volumes : (m,) float array, signed or not (the absolute value is used)
    degenerate : (m,) bool array, optional
        Cells to leave out.

    Returns
    -------
    (n_points, 3) float64
    """
    return _VertexWeights(n_points, tets, volumes, degenerate).average(cell_grad)


def orient_positive(points: np.ndarray, tets: np.ndarray, volumes=None):
    """Swap vertices 1 and 2 of every tet of negative signed volume.

    Parameters
    ----------
    points : (n, 3) float array
    tets : (m, 4) int array
    volumes : (m,) float array, optional

    Returns
    -------
    tets : (m, 4) int64, a new array
    volumes : (m,) float64, the signed volumes after the swap (all >= 0)
    n_flipped : int
    """
    tets = np.array(tets, dtype=np.int64, copy=True)
    if volumes is None:
        volumes = signed_volumes(points, tets)
    neg = volumes < 0
    tets[neg, 1], tets[neg, 2] = tets[neg, 2].copy(), tets[neg, 1].copy()
    return tets, np.abs(volumes), int(np.count_nonzero(neg))


def compact_points(n_points: int, tets: np.ndarray):
    """Renumber points so that only those used by `tets` remain.

    Parameters
    ----------
    n_points : int
    tets : (m, k) int array

    Returns
    -------
    keep : (n_used,) int64, old index of every kept point, increasing
    new_tets : (m, k) int64, `tets` in the new numbering
    """
    used = np.zeros(n_points, dtype=bool)
    used[np.asarray(tets).ravel()] = True
    keep = np.flatnonzero(used)
    remap = np.full(n_points, -1, dtype=np.int64)
    remap[keep] = np.arange(len(keep))
    return keep, remap[tets]


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether `a` and `b` hold the same values bit for bit (unlike ``==``: 0.0 and -0.0 differ, like NaNs match)."""
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return (a.dtype == b.dtype and a.shape == b.shape
            and np.array_equal(a.view(f"u{a.itemsize}"), b.view(f"u{b.itemsize}")))


class _Geometry:
    """What `build_mesh` derives from points and cells alone: kept by a `GeometryCache` for the next mesh."""

    def __init__(self, points, tets):
        e1, e2, e3 = _edges(points, tets)
        signed = _volumes(e1, e2, e3)
        oriented, volumes, self.n_flipped = orient_positive(points, tets, signed)
        if self.n_flipped:   # the oriented cells' edges: vertices 1 and 2 swapped, the same differences
            flipped = (signed < 0)[:, None]
            e1, e2 = np.where(flipped, e2, e1), np.where(flipped, e1, e2)
        self.tets, self.degenerate = oriented, degenerate_mask(points, oriented, volumes)
        self.cells = _CellBasis(points, oriented, self.degenerate, edges=(e1, e2, e3))
        self.vertices = _VertexWeights(len(points), oriented, volumes, self.degenerate)
        self.points, self.given_tets = points, tets

    def keep(self) -> "_Geometry":
        """Kept for later meshes: the points and cells as given copied (what a next mesh is matched against),
        the arrays the meshes share read-only."""
        self.points = self.points.copy()
        self.given_tets = self.tets if not self.n_flipped else self.given_tets.copy()
        for a in (self.points, self.given_tets, self.tets, self.degenerate):
            a.flags.writeable = False
        return self

    def matches(self, points, tets) -> bool:
        return same_bits(points, self.points) and same_bits(tets, self.given_tets)


class GeometryCache:
    """The geometry of the last mesh `build_mesh` made with this cache, for the next one with its points and cells.

    A time series' steps mostly share their points and cells and differ in
    their fields: a step whose points and cells equal the last one's (bit for
    bit, checked) reuses its orientation, degeneracy, edge cross products
    and vertex weights and computes only its gradients, with the same
    operations as a fresh build (the same bits). The meshes built so share
    their (read-only) `tets` and `degenerate` arrays. `reused` counts the
    meshes that reused a geometry.
    """

    def __init__(self):
        self.last = None
        self.reused = 0


# --------------------------------------------------------------------------
# Validation and assembly
# --------------------------------------------------------------------------

def _where(source) -> str:
    return f"{source}: " if source else ""


def _as_float_array(a, name: str, shape_msg: str, source) -> np.ndarray:
    try:
        arr = np.asarray(a)
    except Exception as exc:  # ragged lists and the like
        raise MeshError(f"{_where(source)}{name} is not an array ({exc})") from None
    if arr.dtype.kind not in "fiub":
        raise MeshError(f"{_where(source)}{name} must be numeric, got dtype {arr.dtype}; "
                        f"expected {shape_msg}")
    # A copy, so that the mesh never aliases (and never mutates) the caller's arrays.
    return np.array(arr, dtype=np.float64)


def build_mesh(points, tets, scalar, *, scalar_name: str, gmag=None,
               gmag_name: str | None = None, notes=(), drop_nonfinite: bool = False,
               source: str | None = None, geometry: GeometryCache | None = None) -> TetMesh:
    """Validate raw arrays and assemble a `TetMesh` with gradients.

    Steps: check shapes, dtypes and index ranges; handle non-finite values;
    re-orient tets to positive volume; flag degenerate tets
    (``|V| <= 1e-12 L^3``, ``L`` the bounding-box diagonal of `points`);
    compute per-tet gradients of `scalar` and their volume-weighted
    per-vertex average over non-degenerate tets; take ``g = |grad_v|``
    unless `gmag` is given.

    Parameters
    ----------
    points : (n, 3) array_like of float
    tets : (m, 4) array_like of int
        Point indices in ``0..n-1``.
    scalar : (n,) array_like of float
        The point scalar ``s``.
    scalar_name : str
        Name reported in notes and errors.
    gmag : (n,) array_like of float, optional
        A point array to use as ``g`` instead of ``|grad_v|``.
    gmag_name : str, optional
        Name of that array, for notes and errors.
    notes : iterable of str
        Notes from the reader, kept in front of the ones added here.
    drop_nonfinite : bool
        If False (default), any non-finite point coordinate, scalar or
        `gmag` value is a `MeshError` naming the array and the count. If
        True, the tets touching such points are dropped, then points no
        longer used are dropped, and `notes` says how many of each.
    source : str, optional
        File name put in front of error messages.
    geometry : GeometryCache, optional
        Reuse the geometry of the last mesh built with it where this mesh's
        points and cells are the same (a time series), and keep this one's.

    Returns
    -------
    TetMesh
        `points`, `scalar`, `gmag` as float64, `tets` as int64 with every
        tet of positive (or, if degenerate, tiny) signed volume.

    Raises
    ------
    MeshError
        Wrong shapes or dtypes, out-of-range indices, non-finite values
        (unless dropped), an empty mesh.
    """
    where = _where(source)
    notes = list(notes)
    pts = _as_float_array(points, "points", "shape (n, 3)", source)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise MeshError(f"{where}points must have shape (n, 3), got {pts.shape}")
    n = len(pts)
    t = np.asarray(tets)
    if t.ndim != 2 or t.shape[1] != 4:
        raise MeshError(f"{where}tets must have shape (m, 4), got {t.shape}")
    if t.dtype.kind not in "iu":
        if t.dtype.kind == "f" and t.size and np.all(np.isfinite(t)) and np.all(t == np.round(t)):
            t = t.astype(np.int64)
        elif t.size == 0:
            t = t.astype(np.int64)
        else:
            raise MeshError(f"{where}tets must hold integer point indices, got dtype {t.dtype}")
    t = t.astype(np.int64, copy=False)
    if n == 0 or len(t) == 0:
        raise MeshError(f"{where}empty mesh: {n} points and {len(t)} tetrahedra")
    bad = (t < 0) | (t >= n)
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=1))
        raise MeshError(
            f"{where}tets refer to points outside 0..{n - 1}: {len(rows)} tets, e.g. tet "
            f"{rows[0]} = {t[rows[0]].tolist()}")
    s = _as_float_array(scalar, f"scalar array {scalar_name!r}", "shape (n,)", source)
    if s.ndim == 2 and s.shape[1] == 1:
        s = s[:, 0]
    if s.shape != (n,):
        raise MeshError(f"{where}scalar array {scalar_name!r} must have shape ({n},) "
                        f"(one value per point), got {s.shape}")
    g_in = None
    gname = gmag_name or "gmag"
    if gmag is not None:
        g_in = _as_float_array(gmag, f"gradient-magnitude array {gname!r}", "shape (n,)", source)
        if g_in.ndim == 2 and g_in.shape[1] == 1:
            g_in = g_in[:, 0]
        if g_in.shape != (n,):
            raise MeshError(f"{where}gradient-magnitude array {gname!r} must have shape ({n},), "
                            f"got {g_in.shape}")

    # Non-finite values: an error naming the array, or drop the touching cells.
    checks = [("point coordinates", ~np.isfinite(pts).all(axis=1)),
              (f"scalar array {scalar_name!r}", ~np.isfinite(s))]
    if g_in is not None:
        checks.append((f"gradient-magnitude array {gname!r}", ~np.isfinite(g_in)))
    bad_pt = np.zeros(n, dtype=bool)
    for label, mask in checks:
        count = int(np.count_nonzero(mask))
        if count and not drop_nonfinite:
            raise MeshError(f"{where}{label} has {count} non-finite value(s) (NaN or inf) "
                            f"out of {n}; pass drop_nonfinite=True to drop the cells touching them")
        bad_pt |= mask
    if bad_pt.any():
        cell_bad = bad_pt[t].any(axis=1)
        n_drop = int(np.count_nonzero(cell_bad))
        t = t[~cell_bad]
        if len(t) == 0:
            raise MeshError(f"{where}empty mesh: all {n_drop} tetrahedra touch non-finite values")
        keep, t = compact_points(n, t)
        pts, s = pts[keep], s[keep]
        if g_in is not None:
            g_in = g_in[keep]
        notes.append(f"dropped {n_drop} tetrahedra touching {int(bad_pt.sum())} point(s) "
                     f"with non-finite values, and {n - len(keep)} points no longer used")
        n = len(pts)

    last = geometry.last if geometry is not None else None
    if last is not None and last.matches(pts, t):
        geometry.reused += 1
        shape = last
    else:
        shape = _Geometry(pts, t)
        if geometry is not None:
            geometry.last = shape.keep()
    t, degen = shape.tets, shape.degenerate
    if shape.n_flipped:
        notes.append(f"re-oriented {shape.n_flipped} tetrahedra to positive volume")
    n_degen = int(np.count_nonzero(degen))
    notes.append(f"{n_degen} of {len(t)} tetrahedra are degenerate (|V| <= 1e-12 L^3) "
                 "and are ignored for rendering and gradients")
    # Scalars near 1e307 overflow the gradients to inf: no warning here, the callers' range checks
    # (`bivar.core.limits`, the CLI's reports) refuse such a mesh by name.
    with np.errstate(over="ignore", invalid="ignore"):
        grad_t = shape.cells.gradients(s)
        grad_v = shape.vertices.average(grad_t)
        g = np.linalg.norm(grad_v, axis=1) if g_in is None else g_in
    if g_in is not None:
        notes.append(f"gradient magnitude g taken from point array {gname!r}")
    return TetMesh(points=pts, tets=t, scalar=s, scalar_name=str(scalar_name),
                   gradient=grad_v, gmag=g, degenerate=degen, notes=notes)
