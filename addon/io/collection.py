"""Files that list other files: ``.pvd`` collections, ``.pvtu`` / ``.pvts`` partitions, ``.vtm`` multi-blocks.

numpy and the standard library only (the Blender add-on reads them too).
A collection is untrusted like any mesh file, and so is every name it holds:

- an entry is a relative path inside the collection's folder: an absolute
  path or one with ``..`` is refused by name (a collection cannot make bivar
  read files elsewhere);
- a missing, special or oversized entry is named (``piece 2 of 4
  ('part_1.vtu'): ... not found``) before anything is read;
- a collection that lists itself, directly or through others, is named
  instead of recursing, and nesting is limited to `MAX_COLLECTION_DEPTH`.

What the pieces become:

- ``.pvtu`` and ``.vtm``: the pieces' cells appended, cells that
  ``vtkGhostType`` marks as duplicates (or hidden) dropped, and points that
  coincide exactly, with exactly equal point values, welded into one, so
  the pieces of a partitioned run give the single file's mesh;
- ``.pvts``: each piece's points and arrays scattered into the whole
  extent (the layer two pieces share is written once), so the pieces give
  the very grid the single .vts holds;
- ``.pvd``: the data sets of one time step (all of its ``part`` entries,
  merged as a multi-block is); `pvd_steps` gives the steps of a series.

Other parallel kinds (.pvtr, .pvti, .pvtp) are `NotNative`: VTK reads them
in a child process, after `check_collection` has checked their entries.
"""
from __future__ import annotations

import fnmatch
from dataclasses import dataclass
from pathlib import Path, PurePosixPath, PureWindowsPath

import numpy as np

from ..core.errors import MeshError
from .grid import VTK_HEXAHEDRON, NotNative, RawGrid, structured_hexahedra
from .inputs import check_input_file, file_identity, read_input_bytes

__all__ = ["COLLECTION_ENTRIES", "NATIVE_COLLECTIONS", "MAX_COLLECTION_DEPTH", "check_collection",
           "read_collection", "pvd_steps", "entry_path", "weld_points", "merge_unstructured"]

#: Collection files and the XML elements whose attribute names one of their entries (another file).
COLLECTION_ENTRIES = {".pvd": ("DataSet", "file"), ".vtm": ("DataSet", "file"), ".vtmb": ("DataSet", "file"),
                      ".pvtu": ("Piece", "Source"), ".pvts": ("Piece", "Source"), ".pvtr": ("Piece", "Source"),
                      ".pvti": ("Piece", "Source"), ".pvtp": ("Piece", "Source")}
#: The collections `read_collection` merges itself; the others go to VTK.
NATIVE_COLLECTIONS = (".pvd", ".vtm", ".vtmb", ".pvtu", ".pvts")
#: Collections inside collections, at most this deep.
MAX_COLLECTION_DEPTH = 16
#: A collection lists file names, nothing else: no real one comes near this.
MAX_COLLECTION_BYTES = 4 << 20
#: vtkGhostType cell bits (vtkDataSetAttributes): DUPLICATECELL (another piece owns the cell), HIDDENCELL.
GHOST_CELL_DROP = 1 | 32


def is_collection(path) -> bool:
    return Path(path).suffix.lower() in COLLECTION_ENTRIES


# ==========================================================================
# Entries
# ==========================================================================

def entry_path(collection: Path, name: str, where: str) -> Path:
    """The file a collection's entry `name` names, checked to stay in the collection's folder and to exist.

    `where` ("c.pvd: dataset 2 of 5 ('x.vtu')") starts every message.
    """
    text = name.strip()
    posix = PurePosixPath(text.replace("\\", "/"))
    if posix.is_absolute() or PureWindowsPath(text).drive:
        raise MeshError(f"{where} is an absolute path: a collection's entries must lie in its own folder "
                        "or below it (relative paths)")
    if ".." in posix.parts:
        raise MeshError(f"{where} goes up with '..': a collection's entries must lie in its own folder "
                        "or below it")
    target = collection.parent.joinpath(*posix.parts)
    try:
        check_input_file(target, MeshError, "mesh file")
    except MeshError as exc:
        raise MeshError(f"{where}: {exc}") from None
    return target


def _root(path: Path):
    from .xml_vtk import vtk_xml_root
    return vtk_xml_root(read_input_bytes(path, MeshError, "collection file", MAX_COLLECTION_BYTES), f"{path}: ")


def _chain_of(path: Path, chain: tuple) -> tuple:
    chain = chain + (file_identity(path),)
    if len(chain) > MAX_COLLECTION_DEPTH:
        raise MeshError(f"{path}: collections nested more than {MAX_COLLECTION_DEPTH} deep")
    return chain


def _entries(path: Path, root, chain: tuple) -> list:
    """``[(element, target path, where)]`` of every entry that names a file, each checked (`entry_path`)."""
    tag, attribute = COLLECTION_ENTRIES[path.suffix.lower()]
    nodes = [node for node in root.iter(tag) if node.get(attribute)]   # an empty block names no file
    out = []
    for k, node in enumerate(nodes, 1):
        name = node.get(attribute)
        where = f"{path}: {tag.lower()} {k} of {len(nodes)} ({name[:200]!r})"
        target = entry_path(path, name, where)
        if file_identity(target) in chain:
            raise MeshError(f"{where} leads back to a collection that contains it: a collection cannot "
                            "list itself")
        out.append((node, target, where))
    return out


def check_collection(path, _chain: tuple = ()) -> None:
    """Refuse a collection (.pvd, .vtm, .pvtu, ...) with an entry that is missing, special, escapes or leads back.

    VTK reads a collection with a missing piece as an empty mesh and one that
    lists itself until Python's recursion limit; this names the entry
    instead, before a child process starts. Other files pass unread.
    """
    path = Path(path)
    if not is_collection(path):
        return
    chain = _chain_of(path, _chain)
    for _node, target, _where in _entries(path, _root(path), chain):
        check_collection(target, chain)


# ==========================================================================
# Merging pieces
# ==========================================================================

def weld_points(points: np.ndarray, point_arrays: dict) -> tuple:
    """``(kept, inverse)``: points that coincide exactly and carry exactly equal values joined.

    `kept` are indices of the first copy of each point (in their first
    order), `inverse` maps every old point to its new index. The values
    compared are the coordinates and every point array, so a weld never
    changes a value: points on a piece boundary whose values differ (a field
    discontinuous there) stay apart.
    """
    columns = [np.asarray(points, np.float64).reshape(len(points), -1)]
    columns += [np.asarray(v).reshape(len(points), -1).astype(np.float64) for v in point_arrays.values()]
    key = np.ascontiguousarray(np.concatenate(columns, axis=1))
    # Compare bit patterns (NaN equal to NaN) through a structured view of each row.
    rows = key.view(np.dtype((np.void, key.dtype.itemsize * key.shape[1]))).ravel()
    _, first, inverse = np.unique(rows, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    return first[order], rank[inverse.ravel()]


def _explicit(grid: RawGrid) -> RawGrid:
    """An unstructured view of a structured grid (its cells as VTK hexahedra); unstructured grids as they are."""
    if grid.dims is None:
        return grid
    hexes = structured_hexahedra(grid.dims)
    return RawGrid(np.asarray(grid.coordinates(), np.float64), np.full(len(hexes), VTK_HEXAHEDRON, np.int64),
                   np.arange(len(hexes) + 1, dtype=np.int64) * 8, hexes.ravel(), grid.point_arrays,
                   grid.cell_arrays, grid.active, list(grid.notes))


def _drop_ghost_cells(grid: RawGrid) -> tuple:
    """`grid` without the cells its ``vtkGhostType`` cell array marks as another piece's (or hidden); how many."""
    ghost = grid.cell_arrays.get("vtkGhostType")
    if ghost is None:
        return grid, 0
    ghost = np.asarray(ghost).reshape(-1)
    if len(ghost) != len(grid.types):
        return grid, 0   # grid_to_mesh names the wrong length
    drop = (ghost.astype(np.int64) & GHOST_CELL_DROP) != 0
    if not drop.any():
        return grid, 0
    keep = np.flatnonzero(~drop)
    offsets, conn = _take_cells(np.asarray(grid.offsets, np.int64), np.asarray(grid.conn, np.int64), keep)
    cells = {k: np.asarray(v)[keep] for k, v in grid.cell_arrays.items()}
    return RawGrid(grid.points, grid.types[keep], offsets, conn, grid.point_arrays, cells, grid.active,
                   grid.notes), int(drop.sum())


def _take_cells(offsets: np.ndarray, conn: np.ndarray, ids: np.ndarray) -> tuple:
    """``(offsets, conn)`` of the cells `ids` only (vectorized: no loop over cells)."""
    sizes = (offsets[ids + 1] - offsets[ids]).astype(np.int64)
    new_offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    within = np.arange(new_offsets[-1], dtype=np.int64) - np.repeat(new_offsets[:-1], sizes)
    return new_offsets, conn[np.repeat(offsets[ids], sizes) + within]


def _drop_repeated_cells(types, offsets, conn, cell_arrays) -> tuple:
    """The cells without the later copies of a cell of the same type on the same points (in any order)."""
    sizes = np.diff(offsets)
    keep = np.ones(len(types), dtype=bool)
    for size in np.unique(sizes).tolist():
        ids = np.flatnonzero(sizes == size)
        if len(ids) < 2 or size == 0:
            continue
        corners = np.sort(conn[offsets[ids][:, None] + np.arange(size)], axis=1)
        key = np.ascontiguousarray(np.concatenate([types[ids][:, None], corners], axis=1).astype(np.int64))
        rows = key.view(np.dtype((np.void, 8 * key.shape[1]))).ravel()
        _, first = np.unique(rows, return_index=True)
        repeated = np.ones(len(ids), dtype=bool)
        repeated[first] = False
        keep[ids[repeated]] = False
    n_twice = int(np.count_nonzero(~keep))
    if not n_twice:
        return types, offsets, conn, cell_arrays, 0
    kept = np.flatnonzero(keep)
    new_offsets, new_conn = _take_cells(offsets, conn, kept)
    return (types[kept], new_offsets, new_conn, {k: v[kept] for k, v in cell_arrays.items()}, n_twice)


def merge_unstructured(grids: list, what: str, labels=None) -> RawGrid:
    """One grid of the cells of all `grids`: ghost cells dropped, exact coincident points welded.

    Arrays present in every grid with the same number of components are
    kept; `what` ("pieces", "blocks") names the parts in the notes, `labels`
    (one per grid) in the messages.
    """
    from .grid import check_cell_arrays

    grids = [_explicit(g) for g in grids]
    labels = labels or [f"{what} {k + 1}" for k in range(len(grids))]
    for g, label in zip(grids, labels):
        # A piece's cells refer to its own points: checked here, before the pieces' numbers are shifted.
        _, _, conn = check_cell_arrays(g.types, g.offsets, g.conn, f"{label}: ")
        n = len(g.coordinates())
        if len(conn) and (conn.min() < 0 or conn.max() >= n):
            raise MeshError(f"{label}: a cell refers to point indices outside 0..{n - 1} (the piece has {n} "
                            "points)")
    if len(grids) == 1 and "vtkGhostType" not in grids[0].cell_arrays:
        return grids[0]
    notes, n_ghost = [], 0
    cleaned = []
    for g in grids:
        g, dropped = _drop_ghost_cells(g)
        n_ghost += dropped
        cleaned.append(g)

    def common(kind):
        names = [k for k in getattr(cleaned[0], kind)
                 if all(k in getattr(g, kind) and np.asarray(getattr(g, kind)[k]).shape[1:]
                        == np.asarray(getattr(cleaned[0], kind)[k]).shape[1:] for g in cleaned)]
        return {k: np.concatenate([np.asarray(getattr(g, kind)[k]) for g in cleaned]) for k in names}

    points = np.concatenate([np.asarray(g.coordinates(), np.float64) for g in cleaned])
    base = np.cumsum([0] + [len(g.coordinates()) for g in cleaned])
    conn_base = np.cumsum([0] + [len(g.conn) for g in cleaned])
    conn = np.concatenate([np.asarray(g.conn, np.int64) + b for g, b in zip(cleaned, base)])
    offsets = np.concatenate([np.asarray(g.offsets[:-1], np.int64) + b for g, b in zip(cleaned, conn_base)]
                             + [[conn_base[-1]]]).astype(np.int64)
    types = np.concatenate([np.asarray(g.types, np.int64) for g in cleaned])
    point_arrays, cell_arrays = common("point_arrays"), common("cell_arrays")
    cell_arrays.pop("vtkGhostType", None)
    point_arrays.pop("vtkGhostType", None)
    kept, inverse = weld_points(points, point_arrays)
    if len(kept) < len(points):
        notes.append(f"joined {len(points) - len(kept):,} points shared by the {what} (same position "
                     "and values)")
        points = points[kept]
        point_arrays = {k: v[kept] for k, v in point_arrays.items()}
        conn = inverse[conn]
        types, offsets, conn, cell_arrays, n_twice = _drop_repeated_cells(types, offsets, conn, cell_arrays)
        if n_twice:
            notes.append(f"dropped {n_twice:,} cells that two {what} both hold (the same points), "
                         "which would be integrated twice")
    if len(grids) > 1:
        notes.insert(0, f"merged {len(grids)} {what} into one mesh")
    if n_ghost:
        notes.append(f"dropped {n_ghost:,} ghost cells (vtkGhostType marks them as another piece's)")
    active = next((g.active for g in cleaned if g.active), None)
    return RawGrid(points, types, offsets, conn, point_arrays, cell_arrays, active, notes)


# ==========================================================================
# Reading
# ==========================================================================

def _read_entry(target: Path, read_leaf, chain: tuple, blocks=None) -> RawGrid:
    if target.suffix.lower() in NATIVE_COLLECTIONS:
        return _read(target, read_leaf, chain, blocks)
    if is_collection(target):   # .pvtr, .pvti, ...: the leaf reader (VTK) takes it, after the checks
        check_collection(target, chain)
    return read_leaf(target)


def _pvtu(path: Path, root, read_leaf, chain) -> RawGrid:
    if root.get("type") != "PUnstructuredGrid":
        raise MeshError(f"{path}: a .pvtu must hold a PUnstructuredGrid, not {str(root.get('type'))[:40]}")
    grids, labels = [], []
    for _node, target, where in _entries(path, root, chain):
        grid = _read_entry(target, read_leaf, chain)
        if grid.dims is not None:
            raise MeshError(f"{where}: a structured grid, not an unstructured piece")
        grids.append(grid)
        labels.append(where)
    if not grids:
        raise MeshError(f"{path}: the PUnstructuredGrid lists no Piece")
    return merge_unstructured(grids, "pieces", labels)


def _pvts(path: Path, root, read_leaf, chain) -> RawGrid:
    from .xml_vtk import extent_attribute, extent_dims, scatter_pieces

    if root.get("type") != "PStructuredGrid":
        raise MeshError(f"{path}: a .pvts must hold a PStructuredGrid, not {str(root.get('type'))[:40]}")
    grid_node = root.find("PStructuredGrid")
    if grid_node is None:
        raise MeshError(f"{path}: no PStructuredGrid element")
    whole = extent_attribute(grid_node, "WholeExtent", f"{path}: ")
    entries = _entries(path, root, chain)
    if not entries:
        raise MeshError(f"{path}: the PStructuredGrid lists no Piece")
    points, parrays, carrays, extents, active = [], {}, {}, [], None
    for node, target, where in entries:
        e = extent_attribute(node, "Extent", f"{where}: ")
        if any(e[2 * a] < whole[2 * a] or e[2 * a + 1] > whole[2 * a + 1] for a in range(3)):
            raise MeshError(f"{where}: Extent {e} is outside the WholeExtent {whole}")
        piece = _read_entry(target, read_leaf, chain)
        if piece.dims is None or tuple(piece.dims) != extent_dims(e):
            raise MeshError(f"{where}: holds {piece.dims or 'an unstructured grid'}, not the {extent_dims(e)} "
                            f"points of its Extent {e}")
        points.append(np.asarray(piece.coordinates(), np.float64))
        for store, arrays in ((parrays, piece.point_arrays), (carrays, piece.cell_arrays)):
            for name, values in arrays.items():
                store.setdefault(name, []).append(np.asarray(values))
        extents.append(e)
        active = active or piece.active
    where = f"{path}: "
    merged_points = scatter_pieces({"points": points}, whole, extents, False, where)["points"]
    parrays = scatter_pieces(parrays, whole, extents, False, where)
    carrays = scatter_pieces(carrays, whole, extents, True, where)
    for store in (parrays, carrays):
        store.pop("vtkGhostType", None)
    notes = [f"merged {len(entries)} pieces into the whole extent {whole}"] if len(entries) > 1 else []
    return RawGrid(merged_points, point_arrays=parrays, cell_arrays=carrays, active=active, notes=notes,
                   dims=extent_dims(whole))


def _block_leaves(element, prefix: str) -> list:
    """``[(block path, DataSet element)]`` below a multi-block element; a path joins names with '/'."""
    out = []
    for k, child in enumerate(element):
        if child.tag not in ("Block", "DataSet", "Piece"):
            continue
        name = child.get("name") or f"{child.tag.lower()}{child.get('index', k)}"
        label = f"{prefix}/{name}" if prefix else name
        if child.tag == "DataSet":
            if child.get("file"):
                out.append((label, child))
        else:
            out += _block_leaves(child, label)
    return out


def _block_matches(label: str, pattern: str) -> bool:
    """Whether a block path (``outer/inner``) is chosen by `pattern`: the path, an outer block, or its own name."""
    parts = label.split("/")
    names = ["/".join(parts[:k]) for k in range(1, len(parts) + 1)] + [parts[-1]]
    return any(fnmatch.fnmatchcase(name, pattern) for name in names)


def _vtm(path: Path, root, read_leaf, chain, blocks) -> RawGrid:
    body = root.find("vtkMultiBlockDataSet")
    if root.get("type") not in ("vtkMultiBlockDataSet", None) or body is None:
        raise MeshError(f"{path}: a .vtm must hold a vtkMultiBlockDataSet, not {str(root.get('type'))[:40]}")
    checked = {id(node): (target, where) for node, target, where in _entries(path, root, chain)}
    leaves = _block_leaves(body, "")
    if blocks:
        chosen = [(label, node) for label, node in leaves if any(_block_matches(label, b) for b in blocks)]
        unmatched = [b for b in blocks if not any(_block_matches(label, b) for label, _ in leaves)]
        if unmatched:
            names = ", ".join(label for label, _ in leaves[:20]) or "(none)"
            raise MeshError(f"{path}: no block named {unmatched[0]!r}; the blocks are {names}")
        leaves = chosen
    grids, used, wheres = [], [], []
    for label, node in leaves:
        target, where = checked[id(node)]
        if target.suffix.lower() in _SURFACE_SUFFIXES and not blocks:
            continue   # a boundary surface (PolyData has no 3D cells): not read unless asked for
        grid = _read_entry(target, read_leaf, chain)
        has_3d = grid.dims is not None or np.isin(np.asarray(grid.types), list(_CELLS_3D)).any()
        if not has_3d and not blocks:
            continue   # a boundary surface of the multi-block: nothing to render as a volume
        grids.append(grid)
        used.append(label)
        wheres.append(where)
    if not grids:
        raise MeshError(f"{path}: no block holds 3D cells" + (f" among {', '.join(blocks)}" if blocks else ""))
    merged = merge_unstructured(grids, "blocks", wheres)
    merged.notes.insert(0, f"blocks {', '.join(used[:8])}" + (" ..." if len(used) > 8 else ""))
    return merged


# Files that hold only surfaces.
_SURFACE_SUFFIXES = (".vtp", ".pvtp", ".stl", ".obj", ".ply")
# VTK cell types with a volume (linear and quadratic), for skipping surface blocks.
_CELLS_3D = {10, 11, 12, 13, 14, 24, 25, 26, 27, 29}


@dataclass
class PvdStep:
    """One time step of a .pvd: its time and the files (parts) that make it."""

    time: float
    files: list


def pvd_steps(path, _chain: tuple = ()) -> list:
    """The `PvdStep`\\ s of a .pvd collection, by increasing time (entries without a timestep are time 0).

    Entries of the same time are parts of one step (their ``part`` attribute
    numbers them); the entries' files are checked (`entry_path`).
    """
    path = Path(path)
    chain = _chain_of(path, _chain)
    root = _root(path)
    if root.get("type") != "Collection" or root.find("Collection") is None:
        raise MeshError(f"{path}: a .pvd must hold a Collection, not {str(root.get('type'))[:40]}")
    by_time = {}
    for node, target, where in _entries(path, root, chain):
        text = node.get("timestep", "0")
        try:
            time = float(text)
        except ValueError:
            raise MeshError(f"{where}: timestep {text[:40]!r} is not a number") from None
        if not np.isfinite(time):
            raise MeshError(f"{where}: timestep {text[:40]!r} is not a finite number")
        try:
            part = int(node.get("part", "0"))
        except ValueError:
            raise MeshError(f"{where}: part {node.get('part')[:40]!r} is not a whole number") from None
        by_time.setdefault(time, []).append((part, target))
    if not by_time:
        raise MeshError(f"{path}: the collection lists no DataSet")
    return [PvdStep(t, [target for _, target in sorted(parts, key=lambda p: p[0])])
            for t, parts in sorted(by_time.items())]


def read_pvd_step(path, step: PvdStep, read_leaf, _chain: tuple = (), blocks=None) -> RawGrid:
    """The grid of one step of a .pvd: its parts read and merged (one part as it is)."""
    chain = _chain_of(Path(path), _chain)
    grids = [_read_entry(target, read_leaf, chain, blocks) for target in step.files]
    grid = merge_unstructured(grids, "parts") if len(grids) > 1 else grids[0]
    grid.notes.insert(0, f"time step {step.time:g} of {Path(path).name}")
    return grid


def _read(path: Path, read_leaf, chain: tuple, blocks) -> RawGrid:
    suffix = path.suffix.lower()
    if suffix == ".pvd":
        steps = pvd_steps(path, chain)
        if len(steps) > 1:
            raise MeshError(f"{path}: a time series of {len(steps)} steps (t = {steps[0].time:g} .. "
                            f"{steps[-1].time:g}): pick one with --step K or --time T on the command line, "
                            "or read it with bivar.io.readers.read_series")
        return read_pvd_step(path, steps[0], read_leaf, chain, blocks)
    chain = _chain_of(path, chain)
    root = _root(path)
    if suffix == ".pvtu":
        return _pvtu(path, root, read_leaf, chain)
    if suffix == ".pvts":
        return _pvts(path, root, read_leaf, chain)
    return _vtm(path, root, read_leaf, chain, blocks)


def read_collection(path, read_leaf, *, blocks=None) -> RawGrid:
    """The one `RawGrid` of a .pvtu, .pvts, .vtm or single-step .pvd; `read_leaf(path)` reads each entry.

    `blocks` (names or shell patterns, matched against a block's name or its
    path ``outer/inner``) picks the blocks of a multi-block; default: every
    block with 3D cells.
    """
    path = Path(path)
    if path.suffix.lower() not in NATIVE_COLLECTIONS:
        raise NotNative(path, f"a {path.suffix} collection")
    check_input_file(path, MeshError, "collection file", MAX_COLLECTION_BYTES)
    if blocks and path.suffix.lower() not in (".vtm", ".vtmb", ".pvd"):
        raise MeshError(f"{path}: blocks are chosen in a multi-block (.vtm), not a {path.suffix}")
    return _read(path, read_leaf, (), list(blocks) if blocks else None)
