"""Partitioned input straight to bricks: the pieces of a .pvtu, or the blocks of a .vtm, read
each by one worker, never by the client, and re-bricked on the workers.

Pieces are not bricks: their boxes overlap (a solver's partition follows the mesh, not
planes), so the images of the pieces cannot be composited in any one order. They are
re-bricked instead, exactly:

1. each worker reads its pieces (`bivar.io.readers.read_grid`, ghost cells dropped as
   the reader drops them) and sends back a summary: the box of the points its 3D
   cells use, its arrays, and a sample of its cell centres (every ``stride``-th, the
   same stride for all pieces, so the sample is proportional to the cells);
2. the client builds a k-d tree of k bricks on that sample (`bivar.core.bricks.kd_tree`,
   the splits of `kd_partition`); nothing else of the mesh reaches it;
3. for each brick, every piece whose box reaches it picks its *core* cells (those
   overlapping the brick's box) and sends the keys of the core points that lie in
   another piece's box (position and values, the reader's weld key);
4. every piece then sends the brick's worker its core cells and every cell that
   touches a core point (by key: also across pieces), and the brick's worker merges
   them with the reader's own merge (`bivar.io.collection.merge_unstructured`: the weld,
   repeated cells) and builds the brick's mesh with the reader's `grid_to_mesh`;
5. the brick renders the segments whose midpoint lies in its box (`bivar.core.bricks`),
   and the brick images are composited front to back by direct send
   (`bivar.parallel.bricks`).

Why that is the single file's mesh on every core cell: a core cell's points have every
incident cell of the whole mesh in the brick (step 4), so their gradients, and the point
averages of a cell array, are sums over the same cells; every copy of a core point is in
the brick, so the weld keeps the same first copy, in the same order (pieces in file order,
points in piece order): hexahedra and wedges are split along the same minimum-index
diagonals and faces have the same canonical planes. The cells that only touch a core
point are there for those sums; they do not overlap the brick's box, so none of their
segments is the brick's. The degenerate test takes the whole mesh's size (the union of
the pieces' boxes), and the brick keeps the whole mesh's frame (`bivar.core.bricks.keep_frame`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.bricks import Brick, KdPartition, keep_frame, kd_tree, overlap_margin
from ..core.errors import MeshError
from ..io.grid import VTK_TETRA, gather_cell_blocks
from . import require_dask
from .bricks import BACKENDS, BrickReport, composite_direct_send, render_brick

#: Cell centres sampled for the k-d splits, about this many over all pieces.
SAMPLE_CELLS = 200_000


@dataclass(frozen=True)
class Piece:
    """One entry of a partitioned file: its path and how the messages name it."""

    index: int
    path: str
    label: str


def piece_entries(path, blocks=None) -> list:
    """The `Piece` list of a .pvtu (its pieces) or a .vtm (its blocks, ``blocks`` by name or
    pattern as the reader takes them; surface files skipped unless named), each entry checked
    as the reader checks it. Nothing but the collection file itself is read."""
    from ..io import collection as co

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".pvtu", ".vtm", ".vtmb"):
        raise MeshError(f"{path}: bricks from pieces read a .pvtu or a .vtm; read other files whole "
                        "(bivar.io.readers.read_mesh) and cut them with bivar.parallel.bricks.render_bricks")
    co.check_input_file(path, MeshError, "collection file", co.MAX_COLLECTION_BYTES)
    chain = co._chain_of(path, ())
    root = co._root(path)
    entries = co._entries(path, root, chain)
    if suffix == ".pvtu":
        if blocks:
            raise MeshError(f"{path}: blocks are chosen in a multi-block (.vtm), not a .pvtu")
        chosen = [(target, where) for _node, target, where in entries]
    else:
        body = root.find("vtkMultiBlockDataSet")
        if body is None:
            raise MeshError(f"{path}: a .vtm must hold a vtkMultiBlockDataSet")
        checked = {id(node): (target, where) for node, target, where in entries}
        leaves = co._block_leaves(body, "")
        if blocks:
            unmatched = [b for b in blocks if not any(co._block_matches(label, b) for label, _ in leaves)]
            if unmatched:
                raise MeshError(f"{path}: no block named {unmatched[0]!r}; the blocks are "
                                + (", ".join(label for label, _ in leaves[:20]) or "(none)"))
            leaves = [(label, node) for label, node in leaves if any(co._block_matches(label, b) for b in blocks)]
        chosen = [checked[id(node)] for _label, node in leaves
                  if blocks or checked[id(node)][0].suffix.lower() not in co._SURFACE_SUFFIXES]
    for target, where in chosen:
        if co.is_collection(target):
            raise MeshError(f"{where} is itself a collection: bricks from pieces take one level of pieces; "
                            "read the file whole (bivar.io.readers.read_mesh)")
    if not chosen:
        raise MeshError(f"{path}: lists no piece to read")
    return [Piece(k, str(target), where) for k, (target, where) in enumerate(chosen)]


# ---------------------------------------------------------------------------
# On the workers

def read_piece(piece: Piece):
    """The piece's grid as the reader's merge sees it: unstructured, ghost cells dropped."""
    from ..io import collection as co
    from ..io.readers import read_grid

    grid, _ = co._drop_ghost_cells(co._explicit(read_grid(piece.path)))
    return grid


def _cell_nodes(grid) -> tuple:
    """(offsets, conn) as int64."""
    return np.asarray(grid.offsets, np.int64), np.asarray(grid.conn, np.int64)


def _cell_boxes(grid) -> tuple:
    """(lo, hi) (c, 3) of every cell's nodes."""
    offsets, conn = _cell_nodes(grid)
    points = np.asarray(grid.coordinates(), np.float64)
    if len(conn) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    corners = points[conn]
    starts = offsets[:-1]
    return np.minimum.reduceat(corners, starts, axis=0), np.maximum.reduceat(corners, starts, axis=0)


def summarize_piece(grid) -> dict:
    """What the client needs of a piece to plan the bricks (no cells, no points)."""
    blocks, _ = gather_cell_blocks(grid.types, grid.offsets, grid.conn, "", [])
    used = np.unique(np.concatenate([cells.ravel() for cells, _, _ in blocks])) if blocks else np.zeros(0, int)
    points = np.asarray(grid.coordinates(), np.float64)[used]
    arrays = {kind: [(name, np.asarray(v).shape[1:], np.asarray(v).dtype.str) for name, v in getattr(grid, kind).items()]
              for kind in ("point_arrays", "cell_arrays")}
    return {"cells": int(len(grid.types)), "has_3d": bool(blocks), "active": grid.active,
            # Cells the reader splits into tetrahedra (along minimum-index diagonals: the point order matters).
            "splits": any(t != VTK_TETRA for _, _, t in blocks),
            "lo": points.min(axis=0) if len(points) else None, "hi": points.max(axis=0) if len(points) else None,
            **arrays}


def sample_centres(grid, stride: int) -> np.ndarray:
    """Every ``stride``-th cell's centre (its nodes' mean), float64 (s, 3)."""
    offsets, conn = _cell_nodes(grid)
    ids = np.arange(0, len(offsets) - 1, stride)
    if len(ids) == 0:
        return np.zeros((0, 3))
    points = np.asarray(grid.coordinates(), np.float64)
    sizes = offsets[ids + 1] - offsets[ids]
    at = np.repeat(offsets[ids], sizes) + (np.arange(sizes.sum()) - np.repeat(np.cumsum(sizes) - sizes, sizes))
    sums = np.add.reduceat(points[conn[at]], np.concatenate([[0], np.cumsum(sizes)[:-1]]), axis=0)
    return sums / sizes[:, None]


def point_keys(grid, names: tuple) -> np.ndarray:
    """One bytes key per point: its position and the values of the point arrays ``names``, as
    the reader's weld compares them (`bivar.io.collection.weld_points`: bit for bit, NaN = NaN)."""
    points = np.asarray(grid.coordinates(), np.float64)
    columns = [points.reshape(len(points), -1)]
    columns += [np.asarray(grid.point_arrays[k]).reshape(len(points), -1).astype(np.float64) for k in names]
    key = np.ascontiguousarray(np.concatenate(columns, axis=1))
    return key.view(np.dtype((np.void, key.dtype.itemsize * key.shape[1]))).ravel()


def _ring(grid, ids: np.ndarray, keys: np.ndarray, other_boxes: list) -> dict:
    """A piece's cells ``ids`` for a brick, the box their points span, the keys of all their
    points and of those that lie in another piece's box (where a copy of the point may be)."""
    from ..io.collection import _take_cells

    offsets, conn = _cell_nodes(grid)
    points = np.asarray(grid.coordinates(), np.float64)
    used = np.zeros(len(points), bool)
    if len(ids):
        used[_take_cells(offsets, conn, ids)[1]] = True
    near = np.zeros(len(points), bool)
    for box_lo, box_hi in other_boxes:
        near |= np.all((points >= box_lo) & (points <= box_hi), axis=1)
    return {"ids": ids, "own_keys": keys[used], "shared_keys": keys[used & near],
            "lo": points[used].min(axis=0) if used.any() else None,
            "hi": points[used].max(axis=0) if used.any() else None}


def core_of(grid, lo, hi, margin: float, names: tuple, other_boxes: list) -> dict:
    """A piece's core cells for a brick: those overlapping its box (`_ring`)."""
    cell_lo, cell_hi = _cell_boxes(grid)
    core = np.flatnonzero(np.all((cell_hi >= lo - margin) & (cell_lo <= hi + margin), axis=1))
    return _ring(grid, core, point_keys(grid, names), other_boxes)


def ring_of(grid, previous: dict | None, foreign: list, names: tuple, other_boxes: list) -> dict:
    """The cells of the last ring (``previous``, this piece's; None: none here) and every cell
    of the piece touching one of its points, or a point of another piece's last ring (``foreign``)."""
    offsets, conn = _cell_nodes(grid)
    keys = point_keys(grid, names)
    wanted = [k for k in [previous["own_keys"] if previous else None] + [f["shared_keys"] for f in foreign]
              if k is not None and len(k)]
    take = np.zeros(len(offsets) - 1, bool)
    if wanted:
        touch = np.isin(keys, np.concatenate(wanted))
        take[np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))[touch[conn]]] = True
    if previous is not None:
        take[previous["ids"]] = True
    return _ring(grid, np.flatnonzero(take), keys, other_boxes)


def brick_part(grid, ring: dict, point_names: tuple, cell_names: tuple, active):
    """The cells ``ring`` of a piece, with only their points, in the piece's order, and the common arrays."""
    from ..io.collection import _take_cells
    from ..io.grid import RawGrid

    ids = ring["ids"]
    new_offsets, new_conn = _take_cells(*_cell_nodes(grid), ids)
    used, local = np.unique(new_conn, return_inverse=True)     # ascending: the piece's order kept
    points = np.asarray(grid.coordinates(), np.float64)[used]
    return RawGrid(points, np.asarray(grid.types, np.int64)[ids], new_offsets, local.astype(np.int64).ravel(),
                   {k: np.asarray(grid.point_arrays[k])[used] for k in point_names},
                   {k: np.asarray(grid.cell_arrays[k])[ids] for k in cell_names}, active)


def build_brick_mesh(parts: list, options: dict, whole_lo, whole_hi):
    """The brick's `TetMesh`: the parts merged and converted by the reader, its degenerate
    test at the whole mesh's size, in the whole mesh's frame."""
    from ..core.mesh import DEGENERATE_REL, cell_gradients, signed_volumes, vertex_gradients
    from ..io.collection import merge_unstructured
    from ..io.grid import grid_to_mesh

    parts = [p for p in parts if len(p.types)]
    if not parts:
        return None
    mesh = grid_to_mesh(merge_unstructured(parts, "pieces"), **options)
    size = float(np.linalg.norm(np.asarray(whole_hi, float) - np.asarray(whole_lo, float)))
    volumes = signed_volumes(mesh.points, mesh.tets)
    degenerate = np.abs(volumes) <= DEGENERATE_REL * size ** 3
    if not np.array_equal(degenerate, mesh.degenerate):
        # A cell degenerate at the brick's size and not at the whole mesh's (or back): its
        # gradient and its weight in the point averages change with it, as they would in build_mesh.
        with np.errstate(over="ignore", invalid="ignore"):
            cell = cell_gradients(mesh.points, mesh.tets, mesh.scalar, degenerate=degenerate)
            gradient = vertex_gradients(mesh.n_points, mesh.tets, cell, volumes, degenerate=degenerate)
        gmag = mesh.gmag if options.get("gmag") else np.linalg.norm(gradient, axis=1)
        from dataclasses import replace
        mesh = replace(mesh, degenerate=degenerate, gradient=gradient, gmag=gmag)
    return keep_frame(mesh, whole_lo, whole_hi)


def render_brick_from_parts(parts: list, options: dict, whole_lo, whole_hi, brick, tf, camera, mode, n_parts,
                            backend):
    """Build a brick's mesh from its parts and render it: (image, record)."""
    from .bricks import _reset_peak_rss, peak_rss

    resettable = _reset_peak_rss()
    clock = time.perf_counter()
    mesh = build_brick_mesh(parts, options, whole_lo, whole_hi)
    if mesh is None:
        image, work, frame, cells = np.zeros((camera.height, camera.width, 4), np.float32), 0, 0.0, 0
    else:
        image, work, frame = render_brick(mesh, brick, tf, camera, mode, n_parts, backend)
        cells = mesh.n_tets
    return image, {"brick": brick.index, "cells": cells, "segments": int(work),
                   "seconds": time.perf_counter() - clock, "frame_seconds": frame, "peak_bytes": 0,
                   "peak_rss": peak_rss() if resettable else 0}


# ---------------------------------------------------------------------------
# On the client

def _common(summaries: list, kind: str) -> tuple:
    """The arrays every piece has, with the same components (the merge's rule), in the first piece's order."""
    first = summaries[0][kind]
    shapes = [{name: shape for name, shape, _ in s[kind]} for s in summaries]
    return tuple(name for name, shape, _ in first if all(name in s and s[name] == shape for s in shapes)
                 and name != "vtkGhostType")


def _overlap(lo_a, hi_a, lo_b, hi_b, margin=0.0) -> bool:
    return bool(np.all(hi_a >= lo_b - margin) and np.all(lo_a <= hi_b + margin))


def render_pieces(client, path, tf, camera, *, bricks: int, mode: str = "analytic", n_parts: int = 10,
                  backend: str = "cpu", scalar: str | None = None, gmag: str | None = None, hex_tets: int = 6,
                  blocks=None, timeout: float | None = None):
    """The frame of ``camera`` of the partitioned file ``path`` (.pvtu, .vtm) as ``bricks`` k-d
    bricks built on the workers from its pieces (module docstring).

    Returns ``(image, BrickReport)``; the image equals the one-process image of
    ``read_mesh(path)`` within `bivar.core.bricks.BRICK_TOLERANCE`. ``bytes_moved`` counts the
    compositing (direct send) and the re-bricking: every cell and point array sent to a
    brick's worker from a piece on another worker, and the keys.
    """
    distributed = require_dask()
    if backend not in BACKENDS:
        raise ValueError(f"backend {backend!r}: bricks render on {' or '.join(BACKENDS)}")
    clock = time.perf_counter()
    pieces = piece_entries(path, blocks)
    workers = list(client.scheduler_info().get("workers", {}))

    def on(n):
        return [workers[n % len(workers)]] if workers else None

    grids = [client.submit(read_piece, p, pure=False, workers=on(p.index)) for p in pieces]
    summaries = client.gather([client.submit(summarize_piece, g, pure=False) for g in grids])
    for p, s in zip(pieces, summaries):
        if s["has_3d"] and s["lo"] is None:
            raise MeshError(f"{p.label}: no point of a 3D cell")
    # The reader skips a block without 3D cells unless blocks are named; a .pvtu keeps every piece.
    multiblock = Path(path).suffix.lower() != ".pvtu"
    keep = [k for k, s in enumerate(summaries) if s["has_3d"] or blocks or not multiblock]
    if not any(summaries[k]["has_3d"] for k in keep):
        raise MeshError(f"{path}: no piece holds 3D cells")
    pieces, grids, summaries = [pieces[k] for k in keep], [grids[k] for k in keep], [summaries[k] for k in keep]
    point_names, cell_names = _common(summaries, "point_arrays"), _common(summaries, "cell_arrays")
    active = next((s["active"] for s in summaries if s["active"]), None)
    boxes = [(s["lo"], s["hi"]) if s["lo"] is not None else (np.full(3, np.inf), np.full(3, -np.inf))
             for s in summaries]
    whole_lo = np.min([b[0] for b in boxes], axis=0)
    whole_hi = np.max([b[1] for b in boxes], axis=0)
    margin = overlap_margin(whole_lo, whole_hi)

    stride = max(1, sum(s["cells"] for s in summaries) // SAMPLE_CELLS)
    sample = np.concatenate(client.gather([client.submit(sample_centres, g, stride, pure=False) for g in grids]))
    nodes, leaves = kd_tree(sample, sample, sample, bricks)
    partition = KdPartition(tuple(Brick(n, lo, hi, np.zeros(0, np.int64)) for n, (lo, hi) in enumerate(leaves)),
                            nodes)

    # Tetrahedra need one ring of cells around the core (the gradients' sums); cells that are
    # split need a second, which brings every copy of the first ring's points (their order).
    rings = 2 if any(s["splits"] for s in summaries) else 1
    options = {"scalar": scalar, "gmag": gmag, "hex_tets": hex_tets, "source": str(path)}
    others = [[boxes[r] for r in range(len(pieces)) if r != q] for q in range(len(pieces))]
    results, moved = [], 0
    for brick in partition.bricks:
        last = {q: client.submit(core_of, grids[q], brick.lo, brick.hi, margin, point_names, others[q], pure=False)
                for q, (lo, hi) in enumerate(boxes) if _overlap(lo, hi, brick.lo, brick.hi, margin)}
        for _ in range(rings):
            spans = client.gather([client.submit(_ring_span, last[q], pure=False) for q in last])
            moved += sum(span[2] * (len(last) - 1) for span in spans)    # the keys, to the other pieces
            spans = [span for span in spans if span[0] is not None]
            if not spans:
                break
            span_lo, span_hi = np.min([s[0] for s in spans], axis=0), np.max([s[1] for s in spans], axis=0)
            halo = [q for q, (lo, hi) in enumerate(boxes) if _overlap(lo, hi, span_lo, span_hi)]
            last = {q: client.submit(ring_of, grids[q], last.get(q), [last[p] for p in last if p != q], point_names,
                                     others[q], pure=False) for q in halo}
        parts = [client.submit(brick_part, grids[q], last[q], point_names, cell_names, active, pure=False,
                               workers=on(q)) for q in sorted(last)]
        sizes = client.gather([client.submit(_part_bytes, part, pure=False) for part in parts])
        moved += sum(size for q, size in zip(sorted(last), sizes) if on(q) != on(brick.index))
        results.append(client.submit(render_brick_from_parts, parts, options, whole_lo, whole_hi, brick, tf, camera,
                                     mode, n_parts, backend, pure=False, workers=on(brick.index)))
    distributed.wait(results, timeout=timeout)
    image, records, composite_moved = composite_direct_send(client, results, partition.order(camera), camera,
                                                            workers, timeout)
    return image, BrickReport(records, time.perf_counter() - clock, moved + composite_moved)


def _ring_span(ring: dict) -> tuple:
    """(lo, hi) of a ring's points (None: no cell) and the bytes of its shared keys."""
    return ring["lo"], ring["hi"], int(ring["shared_keys"].nbytes)


def _part_bytes(part) -> int:
    arrays = [part.points, part.types, part.offsets, part.conn, *part.point_arrays.values(),
              *part.cell_arrays.values()]
    return int(sum(np.asarray(a).nbytes for a in arrays))
