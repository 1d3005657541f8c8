"""Mesh files in, `TetMesh` out: the project's only adapter to VTK / pyvista.

Two entry points:

- `read_mesh` reads anything pyvista can read (.vtu, legacy .vtk including
  the 5.1 layout, Exodus, Gmsh .msh through the optional ``meshio`` package,
  ...). pyvista and VTK are imported inside it, so that the rest of the
  package (and `read_plot3d`) works without them.
- `read_plot3d` parses whole-grid binary PLOT3D grid (xyz) and solution (q)
  files with numpy alone.

Both hand plain arrays to `bivar.core.mesh.build_mesh`, which does the
validation and the gradients; the reader only adds what it knows about the
file (which cells were split, which data was averaged, ...) to the notes.
"""
from __future__ import annotations

import contextlib
import importlib.util
import logging
import warnings
from pathlib import Path

import numpy as np

from ..core.errors import MeshError
from ..core.mesh import TetMesh, build_mesh, compact_points
from ..core import tetrahedralize as tz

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
# VTK bookkeeping arrays that are never a useful default scalar.
_INTERNAL_ARRAYS = {"vtkGhostType", "vtkOriginalPointIds", "vtkOriginalCellIds", "vtkValidPointMask"}


# ==========================================================================
# Arrays by name (shared by both readers)
# ==========================================================================

def _component(values: np.ndarray, name: str, spec: str, where: str) -> np.ndarray:
    """Pick component `spec` ("k" or "magnitude") of a multi-component array."""
    ncomp = values.shape[1]
    if spec.lower() in ("magnitude", "mag"):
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


def _select(arrays: dict, request: str, role: str, where: str, listing: str):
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


def _describe(arrays: dict) -> str:
    parts = []
    for name, v in arrays.items():
        v = np.asarray(v)
        c = v.shape[1] if v.ndim == 2 else 1
        parts.append(f"{name!r} ({c} components)" if c > 1 else repr(name))
    return ", ".join(parts) if parts else "(none)"


# ==========================================================================
# VTK / pyvista files
# ==========================================================================

class _DropAll(logging.Filter):
    def filter(self, record):  # noqa: D401 - logging API
        return False


@contextlib.contextmanager
def _quiet_vtk():
    """Silence VTK's own output while reading and collect its error messages.

    VTK reports a corrupt file by printing to stderr (and pyvista forwards it
    to `logging` and `warnings`) while handing back an empty dataset; we want
    one `MeshError` instead, carrying VTK's first complaint.
    """
    import pyvista as pv
    try:
        from pyvista.core.utilities.observers import VtkErrorCatcher
    except ImportError:  # older pyvista
        from pyvista.utilities import VtkErrorCatcher  # type: ignore
    root = logging.getLogger()
    drop = _DropAll()
    root.addFilter(drop)
    verbosity = getattr(pv, "vtk_verbosity", None)
    try:
        with contextlib.ExitStack() as stack:
            stack.enter_context(warnings.catch_warnings())
            warnings.simplefilter("ignore")
            if verbosity is not None:
                stack.enter_context(verbosity("off"))
            catcher = stack.enter_context(VtkErrorCatcher(raise_errors=False, send_to_logging=False))
            yield catcher
    finally:
        root.removeFilter(drop)


def _vtk_errors(catcher) -> list:
    return [str(e.alert).strip() for e in getattr(catcher, "events", []) if e.kind == "ERROR"]


def _load_dataset(path: Path):
    """pyvista.read with every failure turned into a MeshError."""
    import pyvista as pv
    where = f"{path}: "
    with _quiet_vtk() as catcher:
        try:
            data = pv.read(str(path))
        except Exception as exc:  # pyvista raises OSError/ValueError/RuntimeError/...
            reason = str(exc).strip().splitlines()[0].rstrip(".") if str(exc).strip() else type(exc).__name__
            hint = ""
            if path.suffix.lower() == ".msh" and importlib.util.find_spec("meshio") is None:
                hint = " (Gmsh .msh files are read through the optional 'meshio' package: pip install meshio)"
            errors = _vtk_errors(catcher)
            detail = f"; VTK said: {errors[0]}" if errors else ""
            raise MeshError(f"{where}cannot read this file as a mesh: {reason}{hint}{detail}") from None
    errors = _vtk_errors(catcher)
    if data is None:
        raise MeshError(f"{where}cannot read this file as a mesh (the reader returned nothing)")
    if isinstance(data, pv.MultiBlock):
        return data, errors
    if errors and (data.n_points == 0 or data.n_cells == 0):
        raise MeshError(f"{where}cannot read this file as a mesh: VTK said: {errors[0]}")
    return data, errors


def _flatten_blocks(data):
    """Leaves of a (nested) MultiBlock that hold cells."""
    import pyvista as pv
    out = []
    stack = [data]
    while stack:
        item = stack.pop(0)
        if item is None:
            continue
        if isinstance(item, pv.MultiBlock):
            stack[0:0] = [item[i] for i in range(item.n_blocks)]
        elif item.n_cells > 0:
            out.append(item)
    return out


def _cell_dimension(type_id: int) -> int:
    """Topological dimension (0..3) of a VTK cell type."""
    try:
        from vtkmodules.vtkCommonDataModel import vtkCellTypeUtilities as types
    except ImportError:  # VTK before 9.6
        from vtkmodules.vtkCommonDataModel import vtkCellTypes as types
    return int(types.GetDimension(int(type_id)))


def _cells_of_type(types, offsets, conn, type_id: int, n_nodes: int, take: int, where: str):
    """(k, take) connectivity of the cells of one VTK type, and their cell ids."""
    ids = np.flatnonzero(types == type_id)
    start = offsets[ids]
    sizes = offsets[ids + 1] - start
    if np.any(sizes != n_nodes):
        raise MeshError(f"{where}cells of VTK type {type_id} must have {n_nodes} points, "
                        f"found cells with {sorted(set(sizes.tolist()))[:5]}")
    return conn[start[:, None] + np.arange(take)], ids


def gather_cell_blocks(types, offsets, conn, where: str, notes: list) -> tuple:
    """The linear 3D cells of a VTK-style cell array, by type.

    Returns ``blocks`` of ``(connectivity (k, nv), cell ids (k,), linear type)``
    (quadratic cells reduced to their corners, with a note) and ``dropped``
    ({vtk type: count} of the cells that are not 3D cells bivar reads).
    Shared by this reader and the numpy-only one (`bivar.io.native`).
    """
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
    Shared by this reader and the numpy-only one (`bivar.io.native`).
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


def read_mesh(path, *, scalar: str | None = None, gmag: str | None = None,
              drop_nonfinite: bool = False, hex_tets: int = 6) -> TetMesh:
    """Read a mesh file into a `TetMesh`.

    Only the 3D cells are kept: tetrahedra as they are, hexahedra, voxels,
    wedges and pyramids split into conforming tetrahedra by
    `bivar.core.tetrahedralize` (minimum-index diagonal rule), quadratic
    3D cells reduced to their corner nodes; other cells are dropped and the
    notes say so. Points used by no kept cell are dropped. Cell data is
    averaged to points (mean over the incident kept cells).

    Parameters
    ----------
    path : str or path-like
        Any file pyvista reads (.vtu, .vtk, .vtm, .exo, .msh with meshio, ...).
        A multi-block file is merged (coincident points joined).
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

    Returns
    -------
    TetMesh

    Raises
    ------
    MeshError
        Missing or unreadable file, no 3D cells, unknown or multi-component
        array name, non-finite values, point indices out of range, ...
    """
    path = Path(path)
    where = f"{path}: "
    if not path.exists():
        raise MeshError(f"{where}file not found")
    if path.is_dir():
        raise MeshError(f"{where}is a directory, not a mesh file")
    data, vtk_errors = _load_dataset(path)
    notes = [f"read {path.name}"]

    import pyvista as pv
    if isinstance(data, pv.MultiBlock):
        leaves = _flatten_blocks(data)
        if not leaves and vtk_errors:
            raise MeshError(f"{where}cannot read this file as a mesh: VTK said: {vtk_errors[0]}")
        if not leaves:
            raise MeshError(f"{where}empty mesh: no block holds any cell")
        first = leaves[0]
        active = first.point_data.active_scalars_name or first.cell_data.active_scalars_name
        if len(leaves) == 1:
            data = leaves[0]
        else:
            with _quiet_vtk():
                data = pv.MultiBlock(leaves).combine(merge_points=True)
            notes.append(f"merged {len(leaves)} blocks into one mesh (coincident points joined)")
    else:
        active = data.point_data.active_scalars_name or data.cell_data.active_scalars_name
    if data.n_points == 0 or data.n_cells == 0:
        raise MeshError(f"{where}empty mesh: {data.n_points} points and {data.n_cells} cells")
    grid = data if isinstance(data, pv.UnstructuredGrid) else data.cast_to_unstructured_grid()

    points = np.asarray(grid.points, dtype=np.float64)
    n = len(points)
    types = np.asarray(grid.celltypes).astype(np.int64)
    offsets = np.asarray(grid.cell_offsets if hasattr(grid, "cell_offsets") else grid.offset,
                         dtype=np.int64)
    conn = np.asarray(grid.cell_connectivity, dtype=np.int64)

    blocks, dropped = gather_cell_blocks(types, offsets, conn, where, notes)
    def _type_list(d):
        return ", ".join(f"{c} {pv.CellType(t).name if t in pv.CellType._value2member_map_ else t}"
                         for t, c in d.items())
    if not blocks:
        dims = {t: _cell_dimension(t) for t in dropped}
        if max(dims.values(), default=0) < 3:
            raise MeshError(f"{where}2D-only mesh: no 3D cells to render (found {_type_list(dropped)})")
        raise MeshError(f"{where}no supported 3D cells (found {_type_list(dropped)}); bivar reads "
                        "tetrahedra, hexahedra, voxels, wedges, pyramids and quadratic versions of them")
    if dropped:
        notes.append(f"dropped {sum(dropped.values())} cells that are not linear 3D cells "
                     f"({_type_list(dropped)})")

    tets = split_cell_blocks(blocks, points, hex_tets, notes, where)

    # The arrays on offer: point arrays as they are, cell arrays averaged.
    point_arrays = {k: grid.point_data[k] for k in grid.point_data.keys()}
    cell_arrays = {k: grid.cell_data[k] for k in grid.cell_data.keys()}
    listing = f"point arrays {_describe(point_arrays)}; cell arrays {_describe(cell_arrays)}"

    def cell_to_point(values: np.ndarray) -> np.ndarray:
        num = np.zeros(n)
        den = np.zeros(n)
        for cells, ids, _ in blocks:  # one pass per cell type, not per cell
            idx = cells.ravel()
            num += np.bincount(idx, weights=np.repeat(values[ids], cells.shape[1]), minlength=n)
            den += np.bincount(idx, minlength=n)
        return np.divide(num, den, out=np.full(n, np.nan), where=den > 0)

    def pick(request: str, role: str):
        base = request if request in point_arrays or request in cell_arrays else request.rsplit(":", 1)[0]
        if base in point_arrays:
            return _select(point_arrays, request, role, where, listing)
        if base in cell_arrays:
            vals, label = _select(cell_arrays, request, role, where, listing)
            notes.append(f"cell array {label!r} averaged to points (mean of incident cells)")
            return cell_to_point(vals), label
        return _select({}, request, role, where, listing)

    if scalar is None:
        def scalar_like(name):
            v = np.asarray(point_arrays.get(name, cell_arrays.get(name)))
            return v.dtype.kind in "fiub" and (v.ndim == 1 or (v.ndim == 2 and v.shape[1] == 1))

        names = [a for a in (active,) if a] + \
            [k for k in point_arrays if k not in _INTERNAL_ARRAYS] + \
            [k for k in cell_arrays if k not in _INTERNAL_ARRAYS]
        candidates = [k for k in names if scalar_like(k)]
        if not names:
            raise MeshError(f"{where}the file has no point or cell array to use as the scalar")
        # A default must be one number per point; with only vectors on offer,
        # let pick() explain how to choose a component.
        scalar = candidates[0] if candidates else names[0]
        notes.append(f"scalar {scalar!r} chosen by default "
                     f"({'the active scalars' if scalar == active else 'the first array'})")
    s, s_name = pick(scalar, "scalar")
    g, g_name = (None, None) if gmag is None else pick(gmag, "gradient magnitude")

    keep, tets = compact_points(n, tets)
    if len(keep) < n:
        notes.append(f"dropped {n - len(keep)} points used by no 3D cell")
    return build_mesh(points[keep], tets, s[keep], scalar_name=s_name,
                      gmag=None if g is None else g[keep], gmag_name=g_name, notes=notes,
                      drop_nonfinite=drop_nonfinite, source=str(path))


# ==========================================================================
# PLOT3D (numpy only)
# ==========================================================================

#: Names `read_plot3d` offers; "Momentum" also takes ":k" or ":magnitude".
PLOT3D_SCALARS = ("Density", "Momentum", "MomentumMagnitude", "StagnationEnergy", "Pressure",
                  "VelocityMagnitude")


def _ints(buf: bytes, dtype, offset: int, count: int):
    if offset < 0 or offset + 4 * count > len(buf):
        return None
    return np.frombuffer(buf, dtype=dtype, count=count, offset=offset)


def _plot3d_headers(buf: bytes):
    """Every plausible reading of a PLOT3D header.

    Yields (endian, markers, dims, offset of the first data byte).
    `markers` means Fortran unformatted records (a 4-byte length before and
    after each record); `multi` files start with a block count, which must
    be 1 here.
    """
    for endian in "><":
        i4 = np.dtype(endian + "i4")
        for markers in (False, True):
            for multi in (False, True):
                pos = 0
                ok = True
                if multi:
                    if markers:
                        head = _ints(buf, i4, pos, 3)
                        ok = head is not None and head[0] == 4 and head[2] == 4 and head[1] == 1
                        pos += 12
                    else:
                        head = _ints(buf, i4, pos, 1)
                        ok = head is not None and head[0] == 1
                        pos += 4
                if not ok:
                    continue
                if markers:
                    rec = _ints(buf, i4, pos, 5)
                    if rec is None or rec[0] != 12 or rec[4] != 12:
                        continue
                    dims, pos = tuple(int(x) for x in rec[1:4]), pos + 20
                else:
                    rec = _ints(buf, i4, pos, 3)
                    if rec is None:
                        continue
                    dims, pos = tuple(int(x) for x in rec), pos + 12
                if min(dims) < 1 or np.prod(dims, dtype=np.float64) * 12 > len(buf):
                    continue
                yield endian, markers, dims, pos


def _record_ok(buf: bytes, endian: str, pos: int, length: int) -> bool:
    """Fortran record markers `length` at `pos` and after the payload."""
    i4 = np.dtype(endian + "i4")
    a = _ints(buf, i4, pos, 1)
    b = _ints(buf, i4, pos + 4 + length, 1)
    return a is not None and b is not None and a[0] == length and b[0] == length


def _read_bytes(path: Path, what: str) -> bytes:
    if not path.exists():
        raise MeshError(f"{path}: PLOT3D {what} file not found")
    if path.is_dir():
        raise MeshError(f"{path}: is a directory, not a PLOT3D {what} file")
    buf = path.read_bytes()
    if len(buf) < 12:
        raise MeshError(f"{path}: PLOT3D {what} file is too short ({len(buf)} bytes) to hold a header")
    return buf


_TRIED = ("big/little endian, with/without Fortran record markers, with/without a block count, "
          "float32/float64")


def _parse_plot3d_grid(path: Path):
    buf = _read_bytes(path, "grid")
    best = None
    for endian, markers, dims, pos in _plot3d_headers(buf):
        npts = int(np.prod(dims))
        for fsize in (4, 8):
            for iblank in (False, True):
                need = 3 * npts * fsize + (4 * npts if iblank else 0)
                start = pos + 4 if markers else pos
                end = start + need + (4 if markers else 0)
                if end > len(buf) or (markers and not _record_ok(buf, endian, pos, need)):
                    continue
                trailing = len(buf) - end
                if trailing >= 4 * npts:
                    continue  # a whole array left over: not this layout (a q file, say)
                key = (trailing, fsize != 4, iblank)
                if best is None or key < best[0]:
                    best = (key, endian, markers, dims, start, fsize, iblank, trailing)
    if best is None:
        raise MeshError(f"{path}: not a whole-grid binary PLOT3D grid of one 3D block "
                        f"({len(buf)} bytes; tried {_TRIED})")
    _, endian, markers, dims, start, fsize, iblank, trailing = best
    npts = int(np.prod(dims))
    xyz = np.frombuffer(buf, dtype=np.dtype(f"{endian}f{fsize}"), count=3 * npts, offset=start)
    points = xyz.reshape(3, npts).T.astype(np.float64)  # x, y, z blocks, each i fastest
    layout = dict(endian="big" if endian == ">" else "little", markers=markers, dims=dims,
                  precision=f"float{8 * fsize}", iblank=iblank, trailing=trailing)
    return points, layout


def _parse_plot3d_q(path: Path, dims, grid_layout):
    buf = _read_bytes(path, "solution (q)")
    best = None
    npts = int(np.prod(dims))
    want_endian = ">" if grid_layout["endian"] == "big" else "<"
    want_fsize = 8 if grid_layout["precision"] == "float64" else 4
    found_dims = set()
    for endian, markers, qdims, pos in _plot3d_headers(buf):
        found_dims.add(qdims)
        if qdims != tuple(dims):
            continue
        for fsize in (4, 8):
            head_len, body_len = 4 * fsize, 5 * npts * fsize
            if markers:
                if not (_record_ok(buf, endian, pos, head_len)
                        and _record_ok(buf, endian, pos + head_len + 8, body_len)):
                    continue
                head_at, body_at = pos + 4, pos + head_len + 12
                end = body_at + body_len + 4
            else:
                head_at, body_at = pos, pos + head_len
                end = body_at + body_len
            if end > len(buf):
                continue
            trailing = len(buf) - end
            if trailing >= 4 * npts:
                continue  # a whole array left over: not this layout
            key = (trailing, endian != want_endian, fsize != want_fsize)
            if best is None or key < best[0]:
                best = (key, endian, fsize, head_at, body_at, trailing)
    if best is None:
        if found_dims and tuple(dims) not in found_dims:
            raise MeshError(f"{path}: PLOT3D solution dims {sorted(found_dims)[0]} do not match "
                            f"the grid's {tuple(dims)}")
        raise MeshError(f"{path}: not a whole-grid binary PLOT3D solution (q) file for a "
                        f"{dims} grid with 5 variables ({len(buf)} bytes; tried {_TRIED})")
    _, endian, fsize, head_at, body_at, trailing = best
    ftype = np.dtype(f"{endian}f{fsize}")
    head = np.frombuffer(buf, dtype=ftype, count=4, offset=head_at).astype(np.float64)
    q = np.frombuffer(buf, dtype=ftype, count=5 * npts, offset=body_at).reshape(5, npts)
    return q.astype(np.float64), head, trailing


def _plot3d_arrays(q: np.ndarray, gamma: float) -> dict:
    """The named point arrays derived from the 5 Q variables (n each)."""
    rho, mom, energy = q[0], q[1:4].T, q[4]
    with np.errstate(divide="ignore", invalid="ignore"):
        mom2 = np.einsum("ij,ij->i", mom, mom)
        return {
            "Density": rho,
            "Momentum": mom,
            "MomentumMagnitude": np.sqrt(mom2),
            "StagnationEnergy": energy,
            # Ideal gas: p = (gamma - 1) (E - |m|^2 / (2 rho)) (VTK's function 110).
            "Pressure": (gamma - 1.0) * (energy - 0.5 * mom2 / rho),
            "VelocityMagnitude": np.sqrt(mom2) / np.abs(rho),
        }


def read_plot3d(xyz, q, *, scalar: str = "Density", gmag: str | None = None,
                drop_nonfinite: bool = False, gamma: float = 1.4) -> TetMesh:
    """Read a PLOT3D structured grid and its Q solution as a tetrahedral mesh.

    Whole-grid binary files of one 3D block are supported. The layout is
    detected from the file sizes and header: byte order, float32 or float64,
    Fortran record markers or none, an optional leading block count of 1, an
    optional IBLANK array in the grid (read past, not applied). Trailing
    bytes after the data are ignored and noted, as long as they are fewer
    than one float32 array (``4 nx ny nz`` bytes); more than that means the
    layout is not the one guessed (a solution file given as the grid, say). Each hexahedral cell is
    split into 6 tetrahedra by `freudenthal_structured`.

    Parameters
    ----------
    xyz : str or path-like
        Grid file: dims ``(nx, ny, nz)`` then x, y, z, each i fastest.
    q : str or path-like
        Solution file: the same dims, 4 reals (free-stream Mach, angle of
        attack, Reynolds number, time), then 5 variables: density, 3
        momentum components, stagnation energy per unit volume.
    scalar : str
        One of Density, MomentumMagnitude, StagnationEnergy, Pressure,
        VelocityMagnitude, or "Momentum:k" (k = 0, 1, 2).
    gmag : str, optional
        One of the same names, used as ``g`` instead of ``|grad_v|``.
    drop_nonfinite : bool
        Drop cells touching NaN/inf values instead of failing.
    gamma : float
        Ratio of specific heats for Pressure.

    Returns
    -------
    TetMesh
        ``6 (nx-1)(ny-1)(nz-1)`` tets; points numbered ``i + nx (j + ny k)``.
    """
    xyz, q = Path(xyz), Path(q)
    points, layout = _parse_plot3d_grid(xyz)
    dims = layout["dims"]
    if min(dims) < 2:
        raise MeshError(f"{xyz}: PLOT3D grid dims {dims} have no 3D cell (each must be >= 2)")
    qvals, head, trailing = _parse_plot3d_q(q, dims, layout)
    arrays = _plot3d_arrays(qvals, gamma)
    where = f"{q}: "
    listing = _describe(arrays)
    s, s_name = _select(arrays, scalar, "scalar", where, listing)
    g, g_name = (None, None) if gmag is None else _select(arrays, gmag, "gradient magnitude",
                                                          where, listing)
    notes = [f"read PLOT3D {xyz.name} + {q.name}: {dims[0]} x {dims[1]} x {dims[2]} points, "
             f"{layout['endian']}-endian {layout['precision']}, "
             f"{'with' if layout['markers'] else 'no'} record markers",
             f"free stream: Mach {head[0]:g}, alpha {head[1]:g}, Re {head[2]:g}, time {head[3]:g}"]
    if layout["iblank"]:
        notes.append(f"{xyz.name}: IBLANK array present and ignored")
    if layout["trailing"]:
        notes.append(f"{xyz.name}: {layout['trailing']} trailing bytes ignored")
    if trailing:
        notes.append(f"{q.name}: {trailing} trailing bytes ignored")
    ncell = (dims[0] - 1) * (dims[1] - 1) * (dims[2] - 1)
    notes.append(f"{ncell} hexahedra split into {6 * ncell} tets (Freudenthal, diagonal c000-c111)")
    tets = tz.freudenthal_structured(dims)
    return build_mesh(points, tets, s, scalar_name=s_name, gmag=g, gmag_name=g_name, notes=notes,
                      drop_nonfinite=drop_nonfinite, source=f"{xyz} + {q.name}")
