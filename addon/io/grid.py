"""What every mesh reader hands on: a `RawGrid` (the file's cells and arrays), then `grid_to_mesh`.

numpy only. The readers of this package (`bivar.io.native` for the formats
bivar parses itself, `bivar.io.foreign` for what only VTK / meshio read)
fill a `RawGrid`; `grid_to_mesh` validates it as untrusted data and does
the same steps for all of them: 3D linear cells split into conforming
tetrahedra (`bivar.core.tetrahedralize`), quadratic 3D cells reduced to
their corners, structured grids split by `freudenthal_structured`, other
cells dropped with a note, cell data averaged to points, unused points
dropped, then `bivar.core.mesh.build_mesh`.
"""
from __future__ import annotations

import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..core import limits
from ..core import tetrahedralize as tz
from ..core.errors import MeshError
from ..core.mesh import TetMesh, build_mesh, compact_points

# VTK cell type ids (vtkCellType.h).
VTK_TETRA, VTK_VOXEL, VTK_HEXAHEDRON, VTK_WEDGE, VTK_PYRAMID = 10, 11, 12, 13, 14
#: Linear 3D cells: type id -> (number of vertices, name used in notes).
LINEAR_3D = {VTK_TETRA: (4, "tetra"), VTK_VOXEL: (8, "voxel"), VTK_HEXAHEDRON: (8, "hexahedron"),
             VTK_WEDGE: (6, "wedge"), VTK_PYRAMID: (5, "pyramid")}
#: Quadratic 3D cells whose first nodes are the corners of a linear cell:
#: type id -> (nodes per cell, linear type of its corners, name).
QUADRATIC_3D = {24: (10, VTK_TETRA, "quadratic tetra"), 25: (20, VTK_HEXAHEDRON, "quadratic hexahedron"),
                26: (15, VTK_WEDGE, "quadratic wedge"), 27: (13, VTK_PYRAMID, "quadratic pyramid"),
                29: (27, VTK_HEXAHEDRON, "triquadratic hexahedron")}
# Names of the cell types a note or an error may mention (vtkCellType.h).
CELL_NAMES = {1: "VERTEX", 2: "POLY_VERTEX", 3: "LINE", 4: "POLY_LINE", 5: "TRIANGLE",
              6: "TRIANGLE_STRIP", 7: "POLYGON", 8: "PIXEL", 9: "QUAD", 10: "TETRA", 11: "VOXEL",
              12: "HEXAHEDRON", 13: "WEDGE", 14: "PYRAMID", 15: "PENTAGONAL_PRISM",
              16: "HEXAGONAL_PRISM", 21: "QUADRATIC_EDGE", 22: "QUADRATIC_TRIANGLE",
              23: "QUADRATIC_QUAD", 24: "QUADRATIC_TETRA", 25: "QUADRATIC_HEXAHEDRON",
              26: "QUADRATIC_WEDGE", 27: "QUADRATIC_PYRAMID", 28: "BIQUADRATIC_QUAD",
              29: "TRIQUADRATIC_HEXAHEDRON", 42: "POLYHEDRON"}
# 3D cell types that bivar cannot use (so the error says "no supported 3D cells", not "2D-only").
OTHER_3D = {15, 16, 42, 32, 33, 34, 48, 49, 50, 51, 67, 68, 71, 72, 73, 74, 75, 76, 77, 78, 79, 80}
#: Coordinates beyond this overflow float64 in the cell volumes (length cubed) and their ratios.
COORDINATE_LIMIT = limits.FLOAT_LIMITS["cpu"]
#: Peak bytes of reading a mesh, per tet and per point (split, orientation, gradients, compaction):
#: 340-370 B per tet measured with tracemalloc on image grids and hexahedral .vtu files.
BYTES_PER_TET, BYTES_PER_POINT = 400, 200
# Meshes whose reading takes less than this (at most 6 tets per cell) are not checked against memory.
_SMALL_MESH_BYTES = 256 << 20
#: Tets per cell of each VTK type (hexahedra: `hex_tets`).
_TETS_PER_CELL = {VTK_TETRA: 1, VTK_WEDGE: 3, VTK_PYRAMID: 2}
# VTK bookkeeping arrays that are never a useful default scalar.
INTERNAL_ARRAYS = {"vtkGhostType", "vtkOriginalPointIds", "vtkOriginalCellIds", "vtkValidPointMask"}
# Names of numbering arrays (GlobalNodeId, PointId, ObjectId, ElementIds, cell_index, ...), lower-cased
# without separators: meaningless to render, so a default scalar is only one of them when nothing else is.
_NUMBERING_SUFFIXES = ("id", "ids", "index", "indices", "idx", "number", "rank")


def is_numbering(name: str) -> bool:
    """Whether an array's name says it numbers points or cells rather than measuring something."""
    flat = "".join(c for c in name.lower() if c.isalnum())
    return flat.endswith(_NUMBERING_SUFFIXES) or name in INTERNAL_ARRAYS


def default_scalar(point_arrays: dict, cell_arrays: dict, active, where: str = "") -> tuple:
    """(name, why) of the array to render when the user names none.

    The active scalars, then the physical fields: floating-point point arrays,
    then cell arrays, then integer ones; with only vectors on offer, the
    length of the first (``Name:magnitude``); numbering arrays
    (`is_numbering`) only when there is nothing else.
    """
    def scalar_like(name):
        v = np.asarray(point_arrays.get(name, cell_arrays.get(name)))
        return v.dtype.kind in "fiub" and (v.ndim == 1 or (v.ndim == 2 and v.shape[1] == 1))

    def vector_like(name):
        v = np.asarray(point_arrays.get(name, cell_arrays.get(name)))
        return v.dtype.kind in "fiu" and v.ndim == 2 and v.shape[1] > 1

    def floating(name):
        return np.asarray(point_arrays.get(name, cell_arrays.get(name))).dtype.kind == "f"

    names = [a for a in (active,) if a and (a in point_arrays or a in cell_arrays)] + \
        [k for k in point_arrays if k != active] + [k for k in cell_arrays if k != active and k not in point_arrays]
    names = [k for k in names if k not in INTERNAL_ARRAYS]
    if not names:
        raise MeshError(f"{where}the file has no point or cell array to use as the scalar")
    fields = [k for k in names if scalar_like(k) and not is_numbering(k)]
    ranked = sorted(fields, key=lambda k: (k != active, not floating(k), k not in point_arrays))
    if ranked:
        name = ranked[0]
        why = "the active scalars" if name == active else "the first physical field"
    elif any(vector_like(k) and not is_numbering(k) for k in names):
        name = next(k for k in names if vector_like(k) and not is_numbering(k))
        why = f"the length of {'the active vectors' if name == active else 'the first vector field'}"
        name += ":magnitude"
    else:
        numbering = [k for k in names if scalar_like(k)]
        name = numbering[0] if numbering else names[0]
        why = "the active scalars" if name == active else "the first array"
    skipped = [k for k in names if is_numbering(k) and k != name]
    if skipped:
        why += "; skipped numbering arrays " + ", ".join(skipped[:4]) + (" ..." if len(skipped) > 4 else "")
    return name, why


def progress_stub(_fraction: float) -> None:
    return None


class NotNative(MeshError):
    """A file (or a feature of one, such as LZ4 compression) that bivar's own reader does not read.

    The command line and the Python API (`bivar.io.readers.read_mesh`) then
    hand the file to VTK in a child process; inside Blender, which has no
    VTK, the message names the command that converts the file.
    """

    def __init__(self, path, what: str):
        path = Path(path)
        target = path.with_suffix(".vtu")
        if target == path:
            target = path.with_name(path.stem + "_converted.vtu")
        self.what = what
        steps = ""
        if path.suffix.lower() in (".e", ".exo", ".ex2", ".exii"):   # time steps: every one, and a .pvd over them
            steps = (f" (its time steps: bivar convert {shlex.quote(str(path))} "
                     f"{shlex.quote(str(path.with_name(path.stem + '_####.vtu')))} writes each, and "
                     f"{path.stem}.pvd over them)")
        super().__init__(f"{path}: {what}, which bivar's own reader (the one Blender uses) does not "
                         f"read; convert it on the command line: bivar convert {shlex.quote(str(path))} "
                         f"{shlex.quote(str(target))}{steps}")


@dataclass
class RawGrid:
    """A grid as a file holds it, before any conversion.

    Unstructured grids fill ``types``, ``offsets`` and ``conn``; structured
    ones (PLOT3D-like: .vts/.vtr/.vti, legacy STRUCTURED_GRID,
    RECTILINEAR_GRID, STRUCTURED_POINTS) give ``dims`` instead, points
    numbered ``i + nx (j + ny k)``.

    Attributes
    ----------
    points : (n, 3) float array, or None while ``make_points`` is pending
    types : (c,) int64 VTK cell type ids
    offsets : (c + 1,) int64, cell k uses ``conn[offsets[k]:offsets[k + 1]]``
    conn : int64 point indices
    point_arrays, cell_arrays : dict name -> (n,) or (n, k) array
    active : name of the active point (or cell) scalars, or None
    notes : list of str
    dims : (nx, ny, nz) of a structured grid, else None
    make_points : callable returning the points of a structured grid whose
        coordinates the file does not store (rectilinear, image data); called
        by `coordinates` only once the arrays have been read, so that a header
        alone cannot make the reader allocate
    times : the time values of a file that holds several steps (Exodus), else empty
    """

    points: np.ndarray | None
    types: np.ndarray | None = None
    offsets: np.ndarray | None = None
    conn: np.ndarray | None = None
    point_arrays: dict = field(default_factory=dict)
    cell_arrays: dict = field(default_factory=dict)
    active: str | None = None
    notes: list = field(default_factory=list)
    dims: tuple | None = None
    make_points: Callable | None = None
    times: list = field(default_factory=list)

    @property
    def n_points(self) -> int:
        if self.dims is not None:
            return int(np.prod(self.dims, dtype=np.int64))
        return len(self.points)

    @property
    def n_cells(self) -> int:
        if self.dims is not None:
            return int(np.prod([max(d - 1, 0) for d in self.dims], dtype=np.int64))
        return len(self.types)

    def coordinates(self) -> np.ndarray:
        if self.points is None:
            self.points = self.make_points()
        return self.points


# ==========================================================================
# Arrays by name
# ==========================================================================

def _component(values: np.ndarray, name: str, spec: str, where: str) -> np.ndarray:
    """Pick component `spec` ("k" or "magnitude") of a multi-component array."""
    ncomp = values.shape[1]
    if spec.lower() in ("magnitude", "mag"):
        with np.errstate(over="ignore", invalid="ignore"):   # an inf magnitude is refused by name later
            return np.linalg.norm(values, axis=1)
    try:
        k = int(spec)
    except ValueError:
        raise MeshError(f"{where}array {name!r}: component {spec!r} is not an integer "
                        f"0..{ncomp - 1} or 'magnitude'") from None
    if not 0 <= k < ncomp:
        raise MeshError(f"{where}array {name!r} has {ncomp} components; component {k} is out of "
                        f"range 0..{ncomp - 1}")
    return values[:, k]


def select_array(arrays: dict, request: str, role: str, where: str, listing: str):
    """Look `request` up in `arrays` (name -> (n,) or (n, c) values).

    Accepts an exact name, or ``"Name:k"`` / ``"Name:magnitude"`` for a
    component of a multi-component array.

    Returns
    -------
    (n,) float64 values, and the name as it will be reported.
    """
    if request in arrays:
        name, spec = request, None
    elif ":" in request and request.rsplit(":", 1)[0] in arrays:
        name, spec = request.rsplit(":", 1)
    else:
        raise MeshError(f"{where}no array named {request!r} for the {role}; available: {listing}")
    values = np.asarray(arrays[name])
    if values.dtype.kind not in "fiub":
        raise MeshError(f"{where}array {name!r} is not numeric (dtype {values.dtype}), "
                        f"so it cannot be the {role}")
    if values.ndim == 2 and values.shape[1] == 1:
        values = values[:, 0]
    if values.ndim == 1:
        if spec is not None:
            raise MeshError(f"{where}array {name!r} has a single component; use {name!r}, "
                            f"not {request!r}")
        return values.astype(np.float64), name
    if values.ndim != 2:
        raise MeshError(f"{where}array {name!r} has shape {values.shape}, not (n,) or (n, c)")
    if spec is None:
        c = values.shape[1]
        raise MeshError(f"{where}array {name!r} has {c} components, the {role} needs one: "
                        f"ask for {name + ':0'!r} .. {name + ':' + str(c - 1)!r}, "
                        f"or {name + ':magnitude'!r}")
    return _component(values.astype(np.float64), name, spec, where), f"{name}:{spec}"


def describe_arrays(arrays: dict) -> str:
    parts = []
    for name, v in arrays.items():
        v = np.asarray(v)
        c = v.shape[1] if v.ndim == 2 else 1
        parts.append(f"{name!r} ({c} components)" if c > 1 else repr(name))
    return ", ".join(parts) if parts else "(none)"


def array_choices(grid: RawGrid) -> list:
    """(name, description) of every array a user may pick, the active scalars first."""
    out = []
    for where, arrays in (("point", grid.point_arrays), ("cell", grid.cell_arrays)):
        for name, values in arrays.items():
            if name in INTERNAL_ARRAYS:
                continue
            values = np.asarray(values)
            if values.ndim == 2 and values.shape[1] > 1:
                out += [(f"{name}:{k}", f"{where} array, component {k}") for k in range(values.shape[1])]
                out.append((f"{name}:magnitude", f"{where} array, vector length"))
            else:
                out.append((name, f"{where} array" + (" (active)" if name == grid.active else "")))
    out.sort(key=lambda item: item[0] != grid.active)
    return out


# ==========================================================================
# Cells
# ==========================================================================

def _type_list(d: dict) -> str:
    return ", ".join(f"{c} {CELL_NAMES.get(t, t)}" for t, c in d.items())


def _cells_of_type(types, offsets, conn, type_id: int, n_nodes: int, take: int, where: str):
    """(k, take) connectivity of the cells of one VTK type, and their cell ids."""
    ids = np.flatnonzero(types == type_id)
    start = offsets[ids]
    sizes = offsets[ids + 1] - start
    if np.any(sizes != n_nodes):
        raise MeshError(f"{where}cells of VTK type {type_id} must have {n_nodes} points, "
                        f"found cells with {sorted(set(sizes.tolist()))[:5]}")
    return conn[start[:, None] + np.arange(take)], ids


def check_cell_arrays(types, offsets, conn, where: str) -> tuple:
    """types, offsets, conn as int64, checked to describe cells inside `conn`."""
    try:
        types = np.asarray(types).astype(np.int64, casting="unsafe", copy=False).ravel()
        offsets = np.asarray(offsets).astype(np.int64, casting="unsafe", copy=False).ravel()
        conn = np.asarray(conn).astype(np.int64, casting="unsafe", copy=False).ravel()
    except (TypeError, ValueError):
        raise MeshError(f"{where}cell arrays are not integers") from None
    if len(offsets) != len(types) + 1:
        raise MeshError(f"{where}{len(types)} cell types for {len(offsets) - 1} cells")
    if len(offsets) and (offsets[0] < 0 or np.any(np.diff(offsets) < 0) or offsets[-1] > len(conn)):
        raise MeshError(f"{where}cell offsets are negative, not increasing or run past the "
                        f"{len(conn)} connectivity entries")
    return types, offsets, conn


def gather_cell_blocks(types, offsets, conn, where: str, notes: list) -> tuple:
    """The linear 3D cells of a VTK-style cell array, by type.

    Returns ``blocks`` of ``(connectivity (k, nv), cell ids (k,), linear type)``
    (quadratic cells reduced to their corners, with a note) and ``dropped``
    ({vtk type: count} of the cells that are not 3D cells bivar reads).
    """
    types, offsets, conn = check_cell_arrays(types, offsets, conn, where)
    present, counts = np.unique(types, return_counts=True)
    dropped, blocks = {}, []
    for t, count in zip(present.tolist(), counts.tolist()):
        if t in LINEAR_3D:
            nv = LINEAR_3D[t][0]
            cells, ids = _cells_of_type(types, offsets, conn, t, nv, nv, where)
            blocks.append((cells, ids, t))
        elif t in QUADRATIC_3D:
            nn, lin, qname = QUADRATIC_3D[t]
            cells, ids = _cells_of_type(types, offsets, conn, t, nn, LINEAR_3D[lin][0], where)
            blocks.append((cells, ids, lin))
            notes.append(f"{count} {qname} cells reduced to their corner nodes (linear interpolation)")
        else:
            dropped[t] = count
    return blocks, dropped


def split_cell_blocks(blocks, points, hex_tets: int, notes: list, where: str = "") -> np.ndarray:
    """Tetrahedra of ``(cells, ids, vtk_type)`` blocks of linear 3D cells.

    A cell that refers to a point index outside ``points`` is a MeshError
    naming the cell. Non-tets are split by `bivar.core.tetrahedralize` (conforming:
    minimum-index face diagonals); what was split is added to ``notes``.
    """
    n = len(points)
    for cells, ids, _ in blocks:
        if cells.size and (cells.min() < 0 or cells.max() >= n):
            bad = ids[np.flatnonzero(((cells < 0) | (cells >= n)).any(axis=1))[0]]
            raise MeshError(f"{where}cell {bad} refers to point indices outside 0..{n - 1} "
                            f"(the file has {n} points)")
    tet_parts, split_notes = [], []
    for cells, _ids, t in blocks:
        if t == VTK_TETRA:
            tet_parts.append(cells)
            continue
        splitter = {VTK_HEXAHEDRON: lambda c: tz.split_hexahedra(c, points, hex_tets),
                    VTK_VOXEL: lambda c: tz.split_voxels(c, points, hex_tets),
                    VTK_WEDGE: lambda c: tz.split_wedges(c, points),
                    VTK_PYRAMID: lambda c: tz.split_pyramids(c, points)}[t]
        tets_t, _parent = splitter(cells)
        tet_parts.append(tets_t)
        split_notes.append(f"{len(cells)} {LINEAR_3D[t][1]} -> {len(tets_t)} tets")
    if split_notes:
        notes.append("split into conforming tetrahedra (minimum-index face diagonals): "
                     + "; ".join(split_notes))
    return np.concatenate(tet_parts)


def structured_hexahedra(dims) -> np.ndarray:
    """(cells, 8) VTK_HEXAHEDRON corners of a structured grid's cells (i fastest)."""
    nx, ny, nz = dims
    i, j, k = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), np.arange(nz - 1), indexing="ij")
    c000 = (i.ravel("F") + nx * (j.ravel("F") + ny * k.ravel("F"))).astype(np.int64)
    corner = np.array([0, 1, 1 + nx, nx, nx * ny, 1 + nx * ny, 1 + nx + nx * ny, nx + nx * ny])
    return c000[:, None] + corner


def check_dims(dims, where: str) -> tuple:
    """Structured grid dims (each >= 1) whose point count stays a sane int64."""
    dims = tuple(int(d) for d in dims)
    if len(dims) != 3 or min(dims) < 1:
        raise MeshError(f"{where}structured grid dims {dims} must be 3 numbers >= 1")
    if dims[0] * dims[1] * dims[2] > 2 ** 48:
        raise MeshError(f"{where}structured grid dims {dims} give more points than any file holds")
    return dims


def lattice_points(axes) -> np.ndarray:
    """Points of a rectilinear grid from its x, y, z coordinates (i fastest)."""
    z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)


def image_points(axes, origin, direction) -> np.ndarray:
    """Points of an image grid: origin + Direction (index * spacing); `axes` are index * spacing."""
    local = lattice_points(axes)
    matrix = np.asarray(direction, dtype=np.float64).reshape(3, 3)
    return np.asarray(origin, dtype=np.float64) + local @ matrix.T


def _tet_count(grid: RawGrid, hex_tets: int) -> int:
    """How many tets the grid's 3D cells will split into (before anything is split)."""
    if grid.dims is not None:
        return 6 * grid.n_cells
    present, counts = np.unique(np.asarray(grid.types), return_counts=True)
    total = 0
    for t, count in zip(present.tolist(), counts.tolist()):
        linear = QUADRATIC_3D[t][1] if t in QUADRATIC_3D else t
        if linear in LINEAR_3D:
            total += count * _TETS_PER_CELL.get(linear, hex_tets)
    return total


def _check_array_lengths(grid: RawGrid, where: str) -> None:
    for kind, arrays, count in (("point", grid.point_arrays, grid.n_points),
                                ("cell", grid.cell_arrays, grid.n_cells)):
        for name, values in arrays.items():
            values = np.asarray(values)
            if values.ndim not in (1, 2) or len(values) != count:
                raise MeshError(f"{where}{kind} array {name!r} has shape {values.shape}, but the grid "
                                f"has {count} {kind}s")


# ==========================================================================
# Grid -> TetMesh
# ==========================================================================

def grid_to_mesh(grid: RawGrid, *, scalar: str | None = None, gmag: str | None = None,
                 drop_nonfinite: bool = False, hex_tets: int = 6, source: str = "",
                 progress=progress_stub, geometry=None) -> TetMesh:
    """Tetrahedralize a `RawGrid` and build the `TetMesh`.

    Only the 3D cells are kept: tetrahedra as they are, hexahedra, voxels,
    wedges and pyramids split into conforming tetrahedra, quadratic 3D cells
    reduced to their corner nodes, structured grids split 6 tets per cell
    (Freudenthal, as PLOT3D); other cells are dropped and the notes say so.
    Points used by no kept cell are dropped. Cell data is averaged to points
    (mean over the incident kept cells).

    Parameters
    ----------
    scalar : str, optional
        Point (or cell) array to use as ``s``. ``"Name:k"`` picks component
        ``k`` of a multi-component array, ``"Name:magnitude"`` its length.
        Default: the file's active scalars, else its first point array, else
        its first cell array.
    gmag : str, optional
        Array to use as ``g`` instead of the gradient magnitude, same syntax.
    drop_nonfinite : bool
        Drop the cells touching NaN/inf values instead of failing.
    hex_tets : {6, 5}
        See `bivar.core.tetrahedralize.split_hexahedra`.
    geometry : bivar.core.mesh.GeometryCache, optional
        Passed to `build_mesh`: a series' steps with the same points and cells share their geometry.
    """
    where = f"{source}: " if source else ""
    notes = list(grid.notes)
    n, n_cells = grid.n_points, grid.n_cells
    if n == 0 or n_cells == 0:
        if grid.dims is not None and n:
            raise MeshError(f"{where}2D-only mesh: structured dims {tuple(grid.dims)} have no 3D cell "
                            "(each must be >= 2)")
        raise MeshError(f"{where}empty mesh: {n} points and {n_cells} cells")
    _check_array_lengths(grid, where)
    point_arrays, cell_arrays = grid.point_arrays, grid.cell_arrays
    if not point_arrays and not cell_arrays:
        raise MeshError(f"{where}the file has no point or cell array to use as the scalar")
    if BYTES_PER_TET * 6 * n_cells + BYTES_PER_POINT * n > _SMALL_MESH_BYTES:  # else not worth asking
        tets_expected = _tet_count(grid, hex_tets)
        limits.check_memory(BYTES_PER_TET * tets_expected + BYTES_PER_POINT * n,
                            f"{where}reading {tets_expected:,} tetrahedra on {n:,} points",
                            "crop or subsample the grid first (for example with VTK or ParaView)")
    points = np.asarray(grid.coordinates(), dtype=np.float64)
    if points.shape != (n, 3):
        raise MeshError(f"{where}points have shape {points.shape}, expected ({n}, 3)")
    reach = np.abs(points).max(initial=0.0)
    if not np.isfinite(reach):  # NaN / inf points are build_mesh's to report (or drop)
        reach = np.abs(points[np.isfinite(points)]).max(initial=0.0)
    if reach > COORDINATE_LIMIT:
        raise MeshError(f"{where}point coordinates reach {reach:.3g}; beyond {COORDINATE_LIMIT:g} the "
                        "cell volumes (length cubed) overflow float64")

    if grid.dims is not None:
        dims = tuple(int(d) for d in grid.dims)
        blocks = None  # the hexahedra, made only if cell data must be averaged to points
        tets = tz.freudenthal_structured(dims)
        notes.append(f"{n_cells} hexahedra of the {dims[0]} x {dims[1]} x {dims[2]} structured grid "
                     f"split into {6 * n_cells} tets (Freudenthal, diagonal c000-c111)")
    else:
        blocks, dropped = gather_cell_blocks(grid.types, grid.offsets, grid.conn, where, notes)
        if not blocks:
            if not any(t in OTHER_3D for t in dropped):
                raise MeshError(f"{where}2D-only mesh: no 3D cells to render (found {_type_list(dropped)})")
            raise MeshError(f"{where}no supported 3D cells (found {_type_list(dropped)}); bivar reads "
                            "tetrahedra, hexahedra, voxels, wedges, pyramids and quadratic versions of them")
        if dropped:
            notes.append(f"dropped {sum(dropped.values())} cells that are not linear 3D cells "
                         f"({_type_list(dropped)})")
        tets = split_cell_blocks(blocks, points, hex_tets, notes, where)
    progress(0.85)

    listing = f"point arrays {describe_arrays(point_arrays)}; cell arrays {describe_arrays(cell_arrays)}"

    def cell_to_point(values):
        num, den = np.zeros(n), np.zeros(n)
        for cells, ids, _ in blocks or [(structured_hexahedra(dims), np.arange(n_cells), VTK_HEXAHEDRON)]:  # one pass per cell type, not per cell
            idx = cells.ravel()
            num += np.bincount(idx, weights=np.repeat(values[ids], cells.shape[1]), minlength=n)
            den += np.bincount(idx, minlength=n)
        return np.divide(num, den, out=np.full(n, np.nan), where=den > 0)

    def pick(request, role):
        base = request if request in point_arrays or request in cell_arrays else request.rsplit(":", 1)[0]
        if base in point_arrays:
            return select_array(point_arrays, request, role, where, listing)
        if base in cell_arrays:
            vals, label = select_array(cell_arrays, request, role, where, listing)
            notes.append(f"cell array {label!r} averaged to points (mean of incident cells)")
            return cell_to_point(vals), label
        return select_array({}, request, role, where, listing)

    active = grid.active
    if scalar is None:
        scalar, why = default_scalar(point_arrays, cell_arrays, active, where)
        notes.append(f"scalar {scalar!r} chosen by default ({why}); --scalar picks another")
    s, s_name = pick(scalar, "scalar")
    g, g_name = (None, None) if gmag is None else pick(gmag, "gradient magnitude")
    if grid.dims is None:
        keep, tets = compact_points(n, tets)
        if len(keep) < n:
            notes.append(f"dropped {n - len(keep)} points used by no 3D cell")
            points, s = points[keep], s[keep]
            g = None if g is None else g[keep]
    mesh = build_mesh(points, tets, s, scalar_name=s_name, gmag=g, gmag_name=g_name, notes=notes,
                      drop_nonfinite=drop_nonfinite, source=source or None, geometry=geometry)
    progress(1.0)
    return mesh
