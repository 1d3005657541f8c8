"""Conforming splits of linear 3D cells into tetrahedra (numpy only).

Two neighbouring cells share a quadrilateral face; if they cut it along
different diagonals the tetrahedral mesh has a crack (or an overlap) there,
which a volume renderer shows as a seam. All splits here therefore cut every
quad face along the diagonal through its vertex of smallest *global* point
index (the rule of Dompierre, Labbe, Vallet and Camarero, "How to subdivide
pyramids, prisms and hexahedra into tetrahedra", 1999). That choice depends
only on the face's four indices, so both cells sharing a face make it.

Given that rule, each cell is split by a *pulling* (coning) triangulation from
its vertex of smallest index ``v0``: every quad face that contains ``v0`` is
cut through ``v0`` (``v0`` is the smallest vertex of that face too), so all
boundary triangles that touch ``v0`` are flat against it and the cell is the
union of the cones from ``v0`` to the remaining boundary triangles:

- pyramid: 2 tets; wedge (prism): 3 tets; hexahedron: 6 tets (or 5 when the
  three faces away from ``v0`` are cut so that a central tet exists and
  ``hex_tets=5`` is asked for).

Cells are given in VTK's vertex order (VTK_HEXAHEDRON, VTK_VOXEL, VTK_WEDGE,
VTK_PYRAMID). Every function returns, with the tets, the row of the input
cell each tet came from, so that callers can map cell data.
"""
from __future__ import annotations

import numpy as np

from .errors import MeshError
from .mesh import orient_positive

# -------------------------------------------------------------------------
# Vertex tables
# -------------------------------------------------------------------------

# VTK_HEXAHEDRON vertex k sits at these unit-cube corners (x, y, z).
_HEX_CORNERS = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                         [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]])
_CORNER_TO_HEX = {tuple(c): k for k, c in enumerate(_HEX_CORNERS)}
# _HEX_PERM[k] reorders a hexahedron so that its vertex k comes first: it
# mirrors the cube in the axes where corner k has coordinate 1 (a mirror
# reverses orientation, which `orient_positive` repairs afterwards).
_HEX_PERM = np.array([[_CORNER_TO_HEX[tuple(c ^ _HEX_CORNERS[k])] for c in _HEX_CORNERS]
                      for k in range(8)])
# VTK_VOXEL orders its corners x fastest, then y, then z.
VOXEL_TO_HEX = np.array([0, 1, 3, 2, 4, 5, 7, 6])

# _WEDGE_PERM[k] reorders a VTK_WEDGE (triangle 0,1,2 joined to 3,4,5 by
# edges 0-3, 1-4, 2-5) so that its vertex k comes first: rotate the two
# triangles together, and swap them when k is on the second one.
_WEDGE_PERM = np.array(
    [[k, (k + 1) % 3, (k + 2) % 3, k + 3, (k + 1) % 3 + 3, (k + 2) % 3 + 3] for k in range(3)]
    + [[k + 3, (k + 1) % 3 + 3, (k + 2) % 3 + 3, k, (k + 1) % 3, (k + 2) % 3] for k in range(3)])


def _check_cells(cells, n_vertices: int, what: str) -> np.ndarray:
    cells = np.asarray(cells)
    if cells.ndim != 2 or cells.shape[1] != n_vertices:
        raise MeshError(f"{what} connectivity must have shape (k, {n_vertices}), got {cells.shape}")
    if cells.size and cells.dtype.kind not in "iu":
        raise MeshError(f"{what} connectivity must hold integer point indices, got {cells.dtype}")
    return cells.astype(np.int64, copy=False)


def _reorder(cells: np.ndarray, perms: np.ndarray) -> np.ndarray:
    """Put each cell's smallest-index vertex first using the symmetry table."""
    first = np.argmin(cells, axis=1)
    return np.take_along_axis(cells, perms[first], axis=1)


def _quad_triangles(c: np.ndarray, a: int, b: int, cc: int, d: int):
    """The two triangles of quad (a, b, cc, d) (local columns of `c`, in cyclic
    order) cut along the diagonal through the quad's smallest global index.

    Returns two (k, 3) arrays.
    """
    va, vb, vc, vd = c[:, a], c[:, b], c[:, cc], c[:, d]
    use_ac = (np.minimum(va, vc) <= np.minimum(vb, vd))[:, None]
    t1 = np.where(use_ac, np.stack([va, vb, vc], 1), np.stack([vb, vc, vd], 1))
    t2 = np.where(use_ac, np.stack([va, vc, vd], 1), np.stack([vb, vd, va], 1))
    return t1, t2, use_ac[:, 0]


def _finish(tets: np.ndarray, parent: np.ndarray, points):
    if points is not None:
        tets, _, _ = orient_positive(np.asarray(points, dtype=np.float64), tets)
    return tets.astype(np.int64, copy=False), parent


# -------------------------------------------------------------------------
# Per-type splits
# -------------------------------------------------------------------------

def split_pyramids(pyramids, points=None):
    """Split VTK_PYRAMID cells into 2 tets each.

    Parameters
    ----------
    pyramids : (k, 5) int array
        Base quad 0-1-2-3 (cyclic), apex 4.
    points : (n, 3) float array, optional
        If given, tets are oriented to positive volume.

    Returns
    -------
    tets : (2k, 4) int64
    parent : (2k,) int64, row of `pyramids` of every tet
    """
    c = _check_cells(pyramids, 5, "pyramid")
    t1, t2, _ = _quad_triangles(c, 0, 1, 2, 3)
    apex = c[:, 4:5]
    tets = np.stack([np.hstack([t1, apex]), np.hstack([t2, apex])], axis=1).reshape(-1, 4)
    return _finish(tets, np.repeat(np.arange(len(c)), 2), points)


def split_wedges(wedges, points=None):
    """Split VTK_WEDGE (triangular prism) cells into 3 tets each.

    Parameters
    ----------
    wedges : (k, 6) int array
        Triangles 0-1-2 and 3-4-5, joined by edges 0-3, 1-4, 2-5.
    points : (n, 3) float array, optional
        If given, tets are oriented to positive volume.

    Returns
    -------
    tets : (3k, 4) int64
    parent : (3k,) int64
    """
    c = _reorder(_check_cells(wedges, 6, "wedge"), _WEDGE_PERM)
    v0 = c[:, 0:1]
    # With v0 smallest, its two quads are cut through v0; what is left to
    # cone from v0 is the far triangle 3-4-5 and the far quad 1-2-5-4.
    t1, t2, _ = _quad_triangles(c, 1, 2, 5, 4)
    tets = np.stack([c[:, [0, 3, 4, 5]], np.hstack([v0, t1]), np.hstack([v0, t2])],
                    axis=1).reshape(-1, 4)
    return _finish(tets, np.repeat(np.arange(len(c)), 3), points)


def split_hexahedra(hexahedra, points=None, hex_tets: int = 6):
    """Split VTK_HEXAHEDRON cells into 6 (or 5) tets each.

    Parameters
    ----------
    hexahedra : (k, 8) int array
        VTK order: bottom quad 0-1-2-3, top quad 4-5-6-7, edges 0-4, 1-5, ...
    points : (n, 3) float array, optional
        If given, tets are oriented to positive volume.
    hex_tets : {6, 5}
        6 (default): cone from the smallest vertex to the 6 triangles of
        the three far faces; always 6 tets, the count VTK's ordered
        triangulator gives. 5: where the three far faces are cut so that
        none of their diagonals reaches the opposite corner, use the
        classic 5-tet split (a central tet and 4 corners); the other cells
        still get 6.

    Returns
    -------
    tets : (k', 4) int64, k' between 5k and 6k
    parent : (k',) int64
    """
    if hex_tets not in (5, 6):
        raise MeshError(f"hex_tets must be 5 or 6, got {hex_tets!r}")
    c = _reorder(_check_cells(hexahedra, 8, "hexahedron"), _HEX_PERM)
    v0 = c[:, 0:1]
    # Far faces of corner 0 (cyclic order); the near ones are all cut through 0.
    top1, top2, top_46 = _quad_triangles(c, 4, 5, 6, 7)
    rgt1, rgt2, rgt_16 = _quad_triangles(c, 1, 2, 6, 5)
    bck1, bck2, bck_27 = _quad_triangles(c, 2, 3, 7, 6)
    six = np.stack([np.hstack([v0, t]) for t in (top1, top2, rgt1, rgt2, bck1, bck2)], axis=1)
    k = len(c)
    if hex_tets == 6:
        return _finish(six.reshape(-1, 4), np.repeat(np.arange(k), 6), points)
    # Diagonals 5-7, 2-5 and 2-7 (none through corner 6) make the 5-tet split possible.
    five = ~top_46 & ~rgt_16 & bck_27
    five_tets = c[five][:, [[0, 2, 5, 7], [0, 1, 2, 5], [0, 2, 3, 7], [0, 4, 5, 7], [6, 2, 5, 7]]]
    tets = np.concatenate([five_tets.reshape(-1, 4), six[~five].reshape(-1, 4)])
    parent = np.concatenate([np.repeat(np.flatnonzero(five), 5), np.repeat(np.flatnonzero(~five), 6)])
    order = np.argsort(parent, kind="stable")  # keep the tets of a cell together, in cell order
    return _finish(tets[order], parent[order], points)


def split_voxels(voxels, points=None, hex_tets: int = 6):
    """Split VTK_VOXEL cells (corners x fastest, then y, then z) like hexahedra.

    Parameters
    ----------
    voxels : (k, 8) int array
    points : (n, 3) float array, optional
    hex_tets : {6, 5}

    Returns
    -------
    tets : (k', 4) int64
    parent : (k',) int64
    """
    c = _check_cells(voxels, 8, "voxel")
    return split_hexahedra(c[:, VOXEL_TO_HEX], points=points, hex_tets=hex_tets)


# -------------------------------------------------------------------------
# Structured grids
# -------------------------------------------------------------------------

def freudenthal_structured(dims, points=None) -> np.ndarray:
    """Freudenthal (Kuhn) 6-tet split of a structured grid.

    Points are numbered ``i + nx * (j + ny * k)`` (i fastest, as in VTK and
    PLOT3D). Cell ``c`` (also i fastest) with lowest corner ``c000`` gives
    rows ``6c .. 6c+5``: for the axis pairs (a, b) in the order xy, xz, yx,
    yz, zx, zy the tet ``(c000, c000+e_a, c000+e_a+e_b, c111)``. All six
    share the diagonal c000-c111 and every face is cut through its lowest
    corner, so the split is conforming (and agrees with the minimum-index
    rule used for unstructured cells).

    Parameters
    ----------
    dims : (3,) ints ``(nx, ny, nz)``, each >= 2
    points : (nx*ny*nz, 3) float array, optional
        If given, tets are oriented to positive volume from the geometry.
        Without it, the three odd permutations get vertices 1 and 2
        swapped, which is positive on a right-handed grid.

    Returns
    -------
    (6 (nx-1)(ny-1)(nz-1), 4) int64
    """
    try:
        nx, ny, nz = (int(d) for d in dims)
    except (TypeError, ValueError):
        raise MeshError(f"structured grid dims must be 3 integers, got {dims!r}") from None
    if min(nx, ny, nz) < 2:
        raise MeshError(f"structured grid dims {(nx, ny, nz)} have no 3D cell (each must be >= 2)")
    e = np.array([1, nx, nx * ny], dtype=np.int64)
    i, j, k = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), np.arange(nz - 1), indexing="ij")
    # ravel in Fortran order so that i varies fastest, like the cell numbering.
    c000 = (i.ravel("F") + nx * (j.ravel("F") + ny * k.ravel("F"))).astype(np.int64)
    c111 = c000 + e.sum()
    pairs = [(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)]
    odd = [False, True, True, False, False, True]  # parity of (a, b, remaining axis)
    rows = []
    for (a, b), flip in zip(pairs, odd):  # 6 permutations, not cells
        p1, p2 = c000 + e[a], c000 + e[a] + e[b]
        if flip:
            p1, p2 = p2, p1
        rows.append(np.stack([c000, p1, p2, c111], axis=1))
    tets = np.stack(rows, axis=1).reshape(-1, 4)
    if points is not None:
        pts = np.asarray(points, dtype=np.float64)
        if pts.shape != (nx * ny * nz, 3):
            raise MeshError(f"structured grid of dims {(nx, ny, nz)} needs {nx * ny * nz} points, "
                            f"got array of shape {pts.shape}")
        tets, _, _ = orient_positive(pts, tets)
    return tets


# -------------------------------------------------------------------------
# Checks
# -------------------------------------------------------------------------

def _row_keys(rows: np.ndarray) -> np.ndarray:
    """One int64 (or void) key per row of a small-int array, for np.unique."""
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    n = int(rows.max()) + 1 if rows.size else 1
    if n ** rows.shape[1] < 2 ** 62:
        key = np.zeros(len(rows), dtype=np.int64)
        for col in range(rows.shape[1]):  # 2 or 3 columns
            key = key * n + rows[:, col]
        return key
    return rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()


def tet_faces(tets):
    """The distinct triangular faces of a tet mesh and how many tets share each.

    Parameters
    ----------
    tets : (m, 4) int array

    Returns
    -------
    faces : (f, 3) int64, vertex indices sorted within each face
    counts : (f,) int64, number of tets having that face (1 on the boundary,
        2 inside; more than 2 means overlapping or non-conforming cells)
    """
    tets = np.asarray(tets, dtype=np.int64)
    faces = np.sort(tets[:, [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]].reshape(-1, 3), axis=1)
    _, first, counts = np.unique(_row_keys(faces), return_index=True, return_counts=True)
    return faces[first], counts
