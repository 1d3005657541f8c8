"""Per-mesh tables of the ray-casting path, the eye's cell, and the choice between the two paths.

The ray caster (addon/shaders/rays_*.glsl) walks each pixel's ray through
the cells by their face neighbours. What it reads per cell is built here
once per mesh, vectorized, from the `CellTable` the projected-tetrahedra
pass uses (the same planes, the same fields), and cached on the planner:

- ``geo`` (m, 20) float32: the 4 inward face planes (as the cell records) and
  4 int32 (stored as their bits) ``4 * neighbour + neighbour's face`` across
  each face, -1 where there is none (the mesh's boundary, a degenerate cell,
  or a seam face with more than one partner): all the walk reads per visited
  cell;
- ``fields`` (m, 24) float32: P0 and the 5 linear fields (read only for the
  cells that integrate);
- ``faces``: the boundary faces as triangles (3 vertices: this corner, the
  other two, and ``4 * cell + face``), rasterized per frame to find where
  rays enter the mesh (only those that can reach one of the frame's pixel centres and that some ray
  may enter by: `face_bounds`, `facing_away`; after the first layer only those near the pixels that
  took an entry: `faces_for_pixels`);
- cell bounding boxes, for locating the eye.

`choose_method` is the choice of ``method="auto"`` (from `bivar.plan.cost` where a model is fitted).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..core.blocks import over_blocks
from ..core.errors import BivarError
from . import interface
from .cells import BLOCK, CellTable

#: Per cell: 4 planes + 4 neighbour slots (the walk), P0 + 5 fields (the integration).
GEO_FLOATS, FIELD_FLOATS = 20, 24
FACE_VERTEX = np.dtype([("p", "f4", 3), ("q", "f4", 3), ("r", "f4", 3), ("face", "i4")])
_OTHERS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])

METHODS = ("pt", "rays", "auto")
#: auto picks rays when the visible cells exceed this many per covered pixel (see `choose_method`).
RAYS_CELLS_PER_PIXEL = 0.5


@dataclass
class RayTables:
    """What the ray caster uploads once per mesh (module docstring)."""

    geo: np.ndarray
    fields: np.ndarray
    faces: np.ndarray          # (3 * n_faces,) FACE_VERTEX
    n_faces: int
    lo: np.ndarray             # (m, 3) float32 cell bounding boxes (cell frame)
    hi: np.ndarray
    planes: np.ndarray         # (m, 4, 4) float32 view of the records' planes
    drawable: np.ndarray
    seconds: float
    box: tuple                 # (lo, hi) (3,) float32 around every cell's box (NaN corners left out)
    face_reach: np.ndarray     # (n_faces,) how far the entry test reaches past a face's corners, in slacks
    _face_spheres: tuple | None = field(default=None, repr=False, compare=False)

    @property
    def n_cells(self) -> int:
        return len(self.geo)

    def face_planes_and_spheres(self) -> tuple:
        """((n_faces, 4) float64 each boundary face's inward plane (unit normal), (n_faces, 3) its corners'
        centre, (n_faces,) their distance from it), made on the first view's `facing_away`."""
        if self._face_spheres is None:
            face = self.faces["face"][::3]
            planes = self.planes[face >> 2, face & 3].astype(np.float64)
            corners = [self.faces["p"][k::3].astype(np.float64) for k in range(3)]
            centre = (corners[0] + corners[1] + corners[2]) / 3.0
            radius = np.sqrt(np.maximum.reduce([((c - centre) ** 2) @ np.ones(3) for c in corners]))
            self._face_spheres = (planes, centre, radius)
        return self._face_spheres

    def locate(self, point, tolerance: float) -> int:
        """A drawable cell containing `point` (cell frame) within `tolerance` (a distance), or -1.

        The cell whose nearest face is farthest from the point wins (the point
        is on a face or an edge: any of its cells starts the walk as well).
        """
        p = np.asarray(point, np.float32)
        lo, hi = self.box
        if (p + tolerance < lo).any() or (p - tolerance > hi).any():
            return -1   # outside every cell's box (the usual eye: 32 ms a new view for 616k cells otherwise)
        near = np.nonzero(self.drawable & (self.lo <= p + tolerance).all(axis=1)
                          & (self.hi >= p - tolerance).all(axis=1))[0]
        if len(near) == 0:
            return -1
        pl = self.planes[near].astype(np.float64)
        depth = (pl[:, :, :3] @ np.asarray(point, np.float64) + pl[:, :, 3]).min(axis=1)
        best = int(np.argmax(depth))
        return int(near[best]) if depth[best] >= -tolerance else -1


def neighbour_slots(cells: CellTable) -> np.ndarray:
    """(m, 4) int32 ``4 * neighbour + its face`` across each face (-1: none).

    From the adjacency's arcs (shared faces and seam pairs) and their local
    faces (`CellTable.arc_faces`). A face slot claimed by more than one arc
    (a seam face with several partners) stays -1: the walk goes on there at
    the next entry into the mesh, as at the boundary.
    """
    m = cells.n_cells
    a, b = np.asarray(cells.arc_a, np.int64), np.asarray(cells.arc_b, np.int64)
    slot_a = a * 4 + cells.arc_faces[:, 0]
    slot_b = b * 4 + cells.arc_faces[:, 1]
    count = np.bincount(np.concatenate([slot_a, slot_b]), minlength=4 * m)
    nb = np.full(4 * m, -1, np.int32)
    for here, there in ((slot_a, slot_b), (slot_b, slot_a)):
        unique = count[here] == 1
        nb[here[unique]] = there[unique]
    return nb.reshape(m, 4)


@dataclass
class _RayGeometry:
    """The part of the ray tables that depends on the cells alone (shared by every time step's table)."""

    geo: np.ndarray
    faces: np.ndarray
    n_faces: int
    lo: np.ndarray
    hi: np.ndarray
    box: tuple
    face_reach: np.ndarray


def build_ray_tables(cells: CellTable) -> RayTables:
    """The ray caster's tables of `cells`; the geometric part is built once per mesh geometry
    (`CellTable.ray_geometry`, which `CellTable.with_fields` tables share)."""
    clock = time.perf_counter()
    rec = cells.records
    m = cells.n_cells
    shape = cells.ray_geometry
    if shape is None:
        shape = cells.ray_geometry = _ray_geometry(cells)
    fields = np.empty((m, FIELD_FLOATS), np.float32)

    def block(cut):
        fields[cut, :3] = rec[cut, :3]
        fields[cut, 3] = 0.0
        fields[cut, 4:] = rec[cut, 28:48]

    over_blocks(block, m, BLOCK)
    return RayTables(shape.geo, fields, shape.faces, shape.n_faces, shape.lo, shape.hi,
                     shape.geo[:, :16].reshape(m, 4, 4), cells.drawable, time.perf_counter() - clock, shape.box,
                     shape.face_reach)


def _ray_geometry(cells: CellTable) -> _RayGeometry:
    rec = cells.records
    m = cells.n_cells
    nb = neighbour_slots(cells)
    geo = np.empty((m, GEO_FLOATS), np.float32)
    pos = rec[:, :12].reshape(m, 4, 3)
    lo, hi = np.empty((m, 3), np.float32), np.empty((m, 3), np.float32)

    def block(cut):   # a block's records stay in the caches for all three
        geo[cut, :16] = rec[cut, 12:28]
        geo[cut, 16:] = nb[cut].view(np.float32)
        p = pos[cut]
        np.minimum(np.minimum(p[:, 0], p[:, 1]), np.minimum(p[:, 2], p[:, 3]), out=lo[cut])
        np.maximum(np.maximum(p[:, 0], p[:, 1]), np.maximum(p[:, 2], p[:, 3]), out=hi[cut])
        # The block's box, NaN corners left out (a column at a time: 6x a reduction over axis 0 of (b, 3)).
        return ([np.fmin.reduce(lo[cut, k]) for k in range(3)], [np.fmax.reduce(hi[cut, k]) for k in range(3)])

    corners = over_blocks(block, m, BLOCK)
    box = ((np.fmin.reduce(np.array([c[0] for c in corners], np.float32), axis=0),
            np.fmax.reduce(np.array([c[1] for c in corners], np.float32), axis=0))
           if corners else (np.full(3, np.inf, np.float32), np.full(3, -np.inf, np.float32)))
    cell, k = np.nonzero((nb < 0) & cells.drawable[:, None])
    tri = pos[cell[:, None], _OTHERS[k]]                                   # (f, 3, 3)
    faces = np.empty((len(cell), 3), FACE_VERTEX)
    for corner in range(3):
        faces["p"][:, corner] = tri[:, corner]
        faces["q"][:, corner] = tri[:, (corner + 1) % 3]
        faces["r"][:, corner] = tri[:, (corner + 2) % 3]
    faces["face"] = (4 * cell + k).astype(np.int32)[:, None]
    return _RayGeometry(geo, faces.reshape(-1), len(cell), lo, hi, box, _face_reach(geo, cell, k, tri))


def _face_reach(geo, cell, k, tri) -> np.ndarray:
    """How far past its corners, in units of the entry test's slack, a boundary face (`cell`, local face `k`,
    corners `tri` (f, 3, 3)) takes entries. The test keeps a crossing of the face's plane within the slack
    of the cell's three other planes: each edge moves out by slack / sin(the dihedral angle there), and a
    corner of angle a by at most the larger of its edges' over sin(a / 2). At least 1; 1e6 where an angle
    is (nearly) zero."""
    rows = np.arange(len(cell))
    planes = geo[:, :16].reshape(-1, 4, 4)[cell, :, :3].astype(np.float64)    # (f, 4, 3) unit inward normals
    sines = np.sqrt(np.maximum(1.0 - np.einsum("fjc,fc->fj", planes, planes[rows, k]) ** 2, 0.0))
    sines[rows, k] = 1.0                                                        # the face itself
    corners = tri.astype(np.float64)
    half_sines = []
    for c in range(3):   # sin(a / 2) = sqrt((1 - cos a) / 2) at each corner
        u, v = corners[:, (c + 1) % 3] - corners[:, c], corners[:, (c + 2) % 3] - corners[:, c]
        norms = np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1)
        cos = np.einsum("fc,fc->f", u, v) / np.where(norms > 0, norms, 1.0)
        half_sines.append(np.sqrt(np.maximum(0.5 * (1.0 - cos), 0.0)) * (norms > 0))
    least = np.maximum(sines.min(axis=1), 1e-6) * np.maximum(np.minimum.reduce(half_sines), 1e-6)
    return np.minimum(1.0 / least, 1e6)


def texture_shape(n_cells: int) -> tuple:
    """(rows, layers) of the per-cell 2D array textures (`interface.RAY_CELL_TEXTURES`) of `n_cells` cells,
    CELLS_PER_ROW cells a row: one layer while its rows fit every GL 4.3 GPU (RAY_ROWS_ONE_LAYER), else
    layers of RAY_ROWS_PER_LAYER rows (the walk then compiles with RAY_LAYERED)."""
    rows = max(1, -(-n_cells // interface.CELLS_PER_ROW))
    if rows <= interface.RAY_ROWS_ONE_LAYER:
        return rows, 1
    return interface.RAY_ROWS_PER_LAYER, -(-rows // interface.RAY_ROWS_PER_LAYER)


def check_texture_size(n_cells: int, size_limit: int, layer_limit: int, where: str):
    """Refuse, by name, a mesh whose per-cell textures exceed a GPU's texture size or layer limit."""
    rows, layers = texture_shape(n_cells)
    width = interface.CELLS_PER_ROW * max(texels for _, _, texels, _, _ in interface.RAY_CELL_TEXTURES)
    if layers > layer_limit or max(width, rows) > size_limit:
        raise BivarError(f"mesh too large for the ray path {where}: {n_cells:,} cells need {layers:,} texture layers "
                         f"of {rows:,} rows, {width:,} texels wide, over this GPU's limits ({layer_limit:,} layers, "
                         f"max_texture_array_layers; {size_limit:,} texels, max_texture_size); use method pt")


#: Pixels a face's box is widened by for rounding (`face_bounds`).
ROUNDING_PX = 0.125


def face_bounds(tables: RayTables, origin, view, A, t, slack: float) -> np.ndarray:
    """(n_faces, 4) float64 pixel boxes (x_lo, x_hi, y_lo, y_hi) of the boundary faces in `view`'s image,
    rows from the bottom: a pixel (x, y) can take an entry from a face only if its centre lies in the face's
    box (`faces_for_rect`).

    A box is the face's projected corners' (`A`, `t`: mesh to world; the faces are in the cell frame,
    relative to `origin`), widened by 1/8 pixel for rounding (the GPU's float32 rays err by 1e-3 pixels at
    16k) and by how far past the face's edges the entry test reaches (`RayTables.face_reach` times `slack`,
    a distance in the cell frame: the test's ``u_entry_slack``), as seen at the face's nearest corner: a
    face that lies between pixel centres holds none. In a perspective view a face that reaches the eye's
    plane gets an infinite box (its projection is unbounded), one behind the eye an empty one. (Over the
    corners by hand, not by reductions over an axis: 7 -> 1.3 ms for 13.5k faces.)
    """
    A = np.asarray(A, float)
    basis = np.array(view.basis(), float) @ A                                  # cell frame -> depth, x, y
    offset = np.array(view.basis(), float) @ (A @ np.asarray(origin, float) + np.asarray(t, float)
                                              - np.asarray(view.position, float))
    eye_frame = (tables.faces["p"].astype(np.float64) @ basis.T + offset).reshape(-1, 3, 3)   # (f, corner, axis)
    depth, x, y = ([eye_frame[:, corner, axis] for corner in range(3)] for axis in range(3))
    sx, sy = view.proj
    cx, cy = view.ndc_shift
    slack_world = float(np.linalg.norm(A, 2)) * slack
    # Pixels each face's reach spans: at unit depth (perspective, divided by the depth below) or anywhere (ortho).
    reach_px = 0.5 * max(view.width * sx, view.height * sy) * slack_world * tables.face_reach
    nearest = np.minimum(np.minimum(depth[0], depth[1]), depth[2])
    behind = np.zeros(len(nearest), bool)
    reaches_eye = behind
    margin = ROUNDING_PX + reach_px
    if not view.is_ortho:
        behind = np.maximum(np.maximum(depth[0], depth[1]), depth[2]) < -slack_world   # no ray reaches it
        reaches_eye = ~behind & ~(nearest > max(slack_world, 1e-9 * float(np.abs(nearest).max(initial=0.0))))
        skip = behind | reaches_eye
        x = [xi / np.where(skip, 1.0, d) for xi, d in zip(x, depth)]
        y = [yi / np.where(skip, 1.0, d) for yi, d in zip(y, depth)]
        margin = ROUNDING_PX + reach_px / np.where(skip, 1.0, nearest)
    bounds = np.empty((len(nearest), 4))
    for column, (values, scale, shift, size) in enumerate(((x, sx, cx, view.width), (y, sy, cy, view.height))):
        lo = np.minimum(np.minimum(values[0], values[1]), values[2])
        hi = np.maximum(np.maximum(values[0], values[1]), values[2])
        bounds[:, 2 * column] = (lo * scale - shift + 1.0) * (0.5 * size) - margin
        bounds[:, 2 * column + 1] = (hi * scale - shift + 1.0) * (0.5 * size) + margin
    bounds[reaches_eye | ~np.isfinite(bounds).all(axis=1)] = (-np.inf, np.inf, -np.inf, np.inf)
    bounds[behind | facing_away(tables, origin, view, A, t)] = (np.inf, -np.inf, np.inf, -np.inf)   # empty boxes
    return bounds


#: A face counts as facing away when its plane's slope along every ray that meets it is below -this (the
#: cosine between ray and normal): float32 rays err by about 1e-7 there.
FACING_AWAY_COSINE = 1e-4


def facing_away(tables: RayTables, origin, view, A, t) -> np.ndarray:
    """(n_faces,) bool: the boundary faces no ray of `view` can enter the mesh by (`face_bounds` gives them
    empty boxes, so no entry layer draws them).

    The entry test keeps a face's fragment only where the ray crosses its plane inwards. Every ray of an
    orthographic view has the same direction; every perspective ray that meets the plane in front of the
    eye crosses it the way the eye's side of it says (inwards only from outside the cell's half-space). So
    about half of a closed surface's faces face away in every view; only those clearly away (by
    `FACING_AWAY_COSINE`) are left out, edge-on ones stay for the exact test."""
    to_local = np.linalg.inv(np.asarray(A, float))
    planes, centre, radius = tables.face_planes_and_spheres()
    with np.errstate(invalid="ignore"):    # a degenerate cell's NaN plane is kept
        if view.is_ortho:
            w = to_local @ np.asarray(view.forward, float)
            return planes[:, :3] @ w < -FACING_AWAY_COSINE * np.linalg.norm(w)
        eye = to_local @ (np.asarray(view.position, float) - np.asarray(t, float)) - np.asarray(origin, float)
        farthest = np.sqrt(((centre - eye) ** 2) @ np.ones(3)) + radius   # at least the farthest corner's distance
        return planes[:, :3] @ eye + planes[:, 3] > FACING_AWAY_COSINE * farthest


def _centre_ranges(boxes: np.ndarray, rect) -> tuple:
    """(x_lo, x_hi, y_lo, y_hi) int64: the pixels of `rect` (x0, y0, w, h; region-relative) whose centres
    (x + 0.5, y + 0.5) each `face_bounds` box holds, empty (lo > hi) where it holds none."""
    x0, y0, w, h = rect
    with np.errstate(invalid="ignore"):    # infinite boxes: inf - 0.5 is inf
        return (np.clip(np.ceil(boxes[:, 0] - 0.5) - x0, 0, w).astype(np.int64),
                np.clip(np.floor(boxes[:, 1] - 0.5) - x0, -1, w - 1).astype(np.int64),
                np.clip(np.ceil(boxes[:, 2] - 0.5) - y0, 0, h).astype(np.int64),
                np.clip(np.floor(boxes[:, 3] - 0.5) - y0, -1, h - 1).astype(np.int64))


def faces_for_rect(bounds: np.ndarray, rect) -> np.ndarray | None:
    """The boundary faces (int32 indices) whose `face_bounds` box holds a pixel centre (x + 0.5, y + 0.5) of
    `rect` (x0, y0, w, h), or None where that is every face (the entry layers then draw them all, without an
    index list)."""
    x_lo, x_hi, y_lo, y_hi = _centre_ranges(bounds, rect)
    hit = (x_lo <= x_hi) & (y_lo <= y_hi)
    return None if hit.all() else np.nonzero(hit)[0].astype(np.int32)


#: Side of the square bins (pixels) `faces_for_pixels` marks the entering pixels in.
LAYER_BIN = 8


def faces_for_pixels(bounds: np.ndarray, faces: np.ndarray | None, pixels: np.ndarray, rect) -> np.ndarray:
    """Of `faces` (indices into `bounds`; None: all), those whose `face_bounds` box may hold the centre of
    one of `pixels` ((h, w) bool over `rect`, rows from the bottom), as int32 indices.

    A face whose box holds none of them can give none of them an entry. The pixels are marked in square
    bins of `LAYER_BIN` (a summed-area table of the bins), so this is a superset: a face is kept when its
    box reaches a bin with a marked pixel."""
    _, _, w, h = rect
    chosen = np.arange(len(bounds)) if faces is None else faces
    boxes = bounds[chosen]
    hb, wb = -(-h // LAYER_BIN), -(-w // LAYER_BIN)
    padded = np.zeros((hb * LAYER_BIN, wb * LAYER_BIN), bool)
    padded[:h, :w] = pixels
    marked = padded.reshape(hb, LAYER_BIN, wb, LAYER_BIN).any(axis=(1, 3))
    table = np.zeros((marked.shape[0] + 1, marked.shape[1] + 1), np.int64)
    table[1:, 1:] = marked.cumsum(axis=0).cumsum(axis=1)
    x_lo, x_hi, y_lo, y_hi = _centre_ranges(boxes, rect)
    some = (x_lo <= x_hi) & (y_lo <= y_hi)
    bx_lo, bx_hi = np.minimum(x_lo, w - 1) // LAYER_BIN, np.maximum(x_hi, 0) // LAYER_BIN + 1
    by_lo, by_hi = np.minimum(y_lo, h - 1) // LAYER_BIN, np.maximum(y_hi, 0) // LAYER_BIN + 1
    count = table[by_hi, bx_hi] - table[by_lo, bx_hi] - table[by_hi, bx_lo] + table[by_lo, bx_lo]
    return chosen[some & (count > 0)].astype(np.int32)


def covered_pixels(lo, hi, view, A, t) -> float:
    """Pixels of the view's region that the box [lo, hi] (mesh frame) can cover (its projected corners' box)."""
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    world = corners @ np.asarray(A, float).T + t - np.asarray(view.position, float)
    forward, right, up = view.basis()
    depth, x, y = world @ forward, world @ right, world @ up
    x0, y0, w, h = view.rect
    if not view.is_ortho:
        if (depth <= 0).any():       # the eye inside the box, or beside it: the whole region
            return float(w * h)
        x, y = x / depth, y / depth
    sx, sy = view.proj
    cx, cy = view.ndc_shift
    px = (x * sx - cx + 1.0) * 0.5 * view.width
    py = (y * sy - cy + 1.0) * 0.5 * view.height
    cw = max(0.0, min(px.max(), x0 + w) - max(px.min(), x0))
    ch = max(0.0, min(py.max(), y0 + h) - max(py.min(), y0))
    return cw * ch


def choose_method(method: str, cells_drawn: int, pixels: float, rays_available: bool, *,
                  predicted: dict | None = None) -> tuple:
    """(method that runs, why): the choice of ``auto``.

    With `predicted` (``{"pt": ms, "rays": ms}`` from `bivar.plan.cost.CostModel`, a model fitted
    to frames timed on this machine) auto takes the faster prediction. Without one (a backend
    with no calibration, such as Blender's gpu module) it falls back on a rule: projected
    tetrahedra cost a sort and a vertex stage per visible cell every view, plus their fragments;
    the ray caster costs the pixels times the cells each ray crosses, and nothing per cell that
    no ray reaches. On llvmpipe (benchmarks/bench_methods.py, docs/performance.md, 256x256:
    Blunt Fin 225k cells, rays 0.36x-0.86x of PT's time; a 1M-cell grid, 0.18x-0.31x; LOx,
    8,750 cells, 0.8x-1.1x) they break even near one visible cell per two covered pixels, so the
    rule takes rays when cells_drawn > RAYS_CELLS_PER_PIXEL * covered pixels.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    if method == "pt":
        return "pt", "asked for"
    if method == "rays":
        return "rays", "asked for"
    if not rays_available:
        return "pt", "auto: this context has no compute shaders (OpenGL 4.3) for the ray path"
    if predicted and "pt" in predicted and "rays" in predicted:
        faster = "rays" if predicted["rays"] < predicted["pt"] else "pt"
        return faster, (f"auto: predicted {predicted['pt']:.0f} ms projected tetrahedra, {predicted['rays']:.0f} ms "
                        "rays (the cost model fitted on this machine)")
    if pixels <= 0:    # a tile beside the mesh: the rays find no entry; PT would still take every cell through its vertex stage
        return "rays", "auto: the mesh's bounding box covers none of the region's pixels"
    ratio = cells_drawn / max(pixels, 1.0)
    if ratio > RAYS_CELLS_PER_PIXEL:
        return "rays", f"auto: {cells_drawn:,} visible cells over {pixels:,.0f} covered pixels ({ratio:.2f} per pixel > {RAYS_CELLS_PER_PIXEL})"
    return "pt", f"auto: {cells_drawn:,} visible cells over {pixels:,.0f} covered pixels ({ratio:.2f} per pixel <= {RAYS_CELLS_PER_PIXEL})"
