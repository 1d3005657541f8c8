"""The frame planner: mesh + transfer function + view -> what a GPU backend uploads and draws.

One planner per mesh, shared by the moderngl backend (`bivar.gl`) and
Blender's ``gpu`` module (`bivar.blender.gpu_pass`); the backends only
compile, upload and draw what a `FramePlan` says. One cache policy:

===================================  ==========================================
change                               rebuilt
===================================  ==========================================
mesh data                            everything (a new planner)
view or object transform (the eye    the order and the cell texture; never
in the mesh's frame)                 the per-cell data
widget ranges, 1D support, mode      the culling mask and the cell texture
region of the image (a tile)         the cell texture (the tile's cells)
widget types, count, emission, ...   the program (backends cache variants)
colours, opacities, shading, unit,   the uniform block only
image size, scene depth
===================================  ==========================================

The order is computed over all drawable cells once per view and filtered by
the culling mask, so a widget edit does not re-sort; a preview may keep the
last order for a small turn (`PREVIEW_TURN`).
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass, field

import numpy as np

from ..core import tables
from ..core.errors import BivarError
from ..core.integrate import APPROX_MAX_PARTS, MODES, approx_budget, approx_cells_capped, approx_widget_rows
from ..core.limits import MeshExtent, check_ranges
from ..core.transfer import TransferFunction, TransferFunctionError, boxes_visible, widget_hits
from ..core.visibility import ORDERS, OrderInfo, visibility_order
from . import interface
from .cells import CellTable, prepare_cells
from .cost import FrameFeatures, covered_fragments, footprint_sample, segment_units
from .rays import (RayTables, build_ray_tables, choose_method, covered_pixels, face_bounds, faces_for_pixels,
                   faces_for_rect, texture_shape)
from .view import View

#: Widget type -> code in ``WIDGET_TYPES``, and the name of the code's define in addon/shaders/widgets.glsl.
#: A tent is a trapezoid with a one-point top: one code.
WIDGET_CODE = {"box": 0, "gaussian": 1, "triangle_bands": 2, "sine_bands": 3, "trapezoid": 4, "tent": 4, "ramp": 5}
WIDGET_CODE_NAME = {"box": "W_BOX", "gaussian": "W_GAUSSIAN", "triangle_bands": "W_TRIANGLE", "sine_bands": "W_SINE",
                    "trapezoid": "W_TRAPEZOID", "tent": "W_TRAPEZOID", "ramp": "W_RAMP"}
MAX_MASK_WIDGETS = 24            # the mask travels as a float texel: exact below 2^24
MAX_PIECES_LIMIT = 1 << 16       # analytic pieces per segment one fragment may integrate
MIN_PIECES = 64
PREVIEW_TURN = 10.0              # degrees a preview may reuse the last visibility order for


class PlanError(BivarError):
    """A frame the GPU pass cannot draw exactly (the message says why and what to do)."""


@dataclass
class FrameStats:
    """What a frame did and where its time went (seconds, by stage)."""

    cells_total: int = 0
    cells_drawn: int = 0
    order: str = ""
    order_exact_graph: bool = False
    cells_in_cycles: int = 0
    resorted: bool = False
    reuploaded: bool = False
    max_pieces: int = 0
    instances: int = 0          # cells drawn for this region (all visible cells for the whole image)
    order_stale: bool = False   # a preview drawn with the last view's order
    method: str = "pt"          # the path that drew the frame: "pt" (projected tetrahedra) or "rays"
    method_reason: str = ""     # why that one ("asked for", or auto's cost model)
    ray_layers: int = 0         # rays: entry layers peeled
    entry_faces: int = 0        # rays: boundary faces the first entry layer rasterized (`RayPlan.faces`)
    layer_faces: list = field(default_factory=list)   # rays: the faces each entry layer with entries rasterized
    cells_visited: int = 0      # rays: cell visits of all rays together
    #: rays, where the frame asked for it (Blender's viewport): (h, 2) float64, each image row's
    #: cell visits and integrated segments, the top row first (the viewport sizes its tiles by them)
    row_steps: object = None
    #: approx mode with an error bound: drawn cells where a segment may need more parts than the
    #: shader's MAX_PARTS (`bivar.core.integrate.approx_cells_capped`): their pixels may exceed the bound
    approx_capped_cells: int = 0
    #: With a cost model (`bivar.plan.cost`): the frame's features, each path's predicted ms and the
    #: predicted ms of the path that ran (beside the measured `frame`).
    features: FrameFeatures | None = None
    predicted: dict = field(default_factory=dict)
    predicted_ms: float = 0.0
    seconds: dict = field(default_factory=dict)

    @property
    def cells_culled(self) -> int:
        return self.cells_total - self.cells_drawn

    @property
    def frame(self) -> float:
        return sum(self.seconds.values())

    def as_ms(self) -> dict:
        """``{"total_ms", "cull_ms", "sort_ms", "upload_ms", "draw_ms", "readback_ms"}`` (the rays' entry
        layers count as draw, as their walk does)."""
        out = {f"{k}_ms": 1e3 * self.seconds.get(k, 0.0) for k in ("cull", "sort", "upload", "draw", "readback")}
        out["draw_ms"] += 1e3 * (self.seconds.get("entry", 0.0) + self.seconds.get("walk", 0.0))
        out["upload_ms"] += 1e3 * self.seconds.get("pack", 0.0)
        out["total_ms"] = 1e3 * self.frame
        if self.predicted_ms:
            out["predicted_ms"] = self.predicted_ms   # the cost model's, before the frame
        return out


@dataclass
class FramePlan:
    """Everything a backend needs for one frame.

    Attributes
    ----------
    defines : dict
        The program variant (``#define``\\ s); ``{}`` when nothing is drawn.
    n_instances : int
        Cells to draw, one instance each, in back-to-front order.
    cell_texture : (rows, CELLS_PER_ROW * CELL_TEXELS * 4) float32 or None
        The cells in draw order, or None when the last one uploaded is still right.
    uniforms : (rows, 4) float32
        The uniform block (`interface.pack_uniforms`).
    rect : (x0, y0, w, h)
        The part of the image drawn (its framebuffer size is w x h).
    stats : FrameStats
    """

    defines: dict
    n_instances: int
    cell_texture: np.ndarray | None
    uniforms: np.ndarray
    rect: tuple
    stats: FrameStats

    @property
    def empty(self) -> bool:
        return not self.defines or self.n_instances == 0

    @property
    def needs_fb_table(self) -> bool:
        return "NEEDS_FB_TABLE" in self.defines


@dataclass
class RayPlan:
    """Everything the ray caster needs for one frame.

    Attributes
    ----------
    defines : dict
        The program variant (`program_defines` plus ``RAY_CAST``); ``{}`` when nothing is drawn.
    tables : RayTables
        The per-mesh tables (uploaded once; the planner keeps them).
    mask : (m,) int32 or None
        Per cell 0 (culled) or its widget mask (1 without one), or None when the last one is still right.
    uniforms : (rows, 4) float32
    eye_cell : int
        The cell holding a perspective eye (every ray starts there), or -1.
    rect : (x0, y0, w, h)
    stats : FrameStats
    faces : (k,) int32 or None
        The boundary faces the entry layers rasterize: those that can reach a pixel centre of `rect`
        (`bivar.plan.rays.faces_for_rect`), or None for all of them.
    face_boxes : (n_faces, 4) float64 or None
        Every boundary face's pixel box in this view (`bivar.plan.rays.face_bounds`), from which
        `next_layer_corners` picks the faces of the layers after the first.
    """

    defines: dict
    tables: RayTables
    mask: np.ndarray | None
    uniforms: np.ndarray
    eye_cell: int
    rect: tuple
    stats: FrameStats
    faces: np.ndarray | None = None
    face_boxes: np.ndarray | None = None

    @property
    def empty(self) -> bool:
        return not self.defines

    @property
    def entry_corners(self) -> np.ndarray | None:
        """(k, 3) int32 vertex indices of `faces` in the tables' face vertices (three a face), the index list
        both backends draw the first entry layer with; None for all faces."""
        return None if self.faces is None else _corners(self.faces)

    def next_layer_corners(self, entered: np.ndarray, drawn: int) -> np.ndarray | None:
        """The index list (as `entry_corners`) for the next entry layer, after one in which the pixels
        `entered` ((h, w) bool over `rect`, rows from the bottom) took an entry and `drawn` faces were drawn;
        None to draw those again.

        Only a pixel that took an entry can take another one beyond it (the walk reads a pixel's layers up
        to its first empty one), and only from a face whose box holds its centre: after the first layer few
        rays are left to re-enter (the Blunt Fin at 512x512: 116k pixels in the first layer, 134 in the
        second, 4 in the third), and a layer that drew every face cost 17-30 ms for them. Kept where it
        leaves out under `LAYER_FACES_KEPT` of the faces."""
        if self.face_boxes is None:
            return None
        faces = faces_for_pixels(self.face_boxes, self.faces, entered, self.rect)
        return _corners(faces) if len(faces) < LAYER_FACES_KEPT * drawn else None

    @property
    def needs_fb_table(self) -> bool:
        return "NEEDS_FB_TABLE" in self.defines


#: A later entry layer draws its own faces (`RayPlan.next_layer_corners`) where they are fewer than this
#: share of the faces drawn before (an index list of nearly all of them would gain nothing).
LAYER_FACES_KEPT = 0.8


def _corners(faces: np.ndarray) -> np.ndarray:
    """(k, 3) int32 vertex indices of boundary faces in the ray tables' face vertices (three a face)."""
    return np.ascontiguousarray(3 * faces.astype(np.int32)[:, None] + np.arange(3, dtype=np.int32))


# ---------------------------------------------------------------------------
# Program variants

def piece_branches(tf: TransferFunction) -> tuple:
    """Which analytic piece branches a transfer function can reach: (ramp, quadrature).

    With weighted emission a piece that one widget lights is closed-form
    whatever the widget; only pieces that several widgets share (their
    support boxes overlap) need the F/B ramp (all linear) or quadrature (some
    Gaussian or sine). Paper emission needs them for single widgets too.
    A colour ramp (weighted emission) sends a Gaussian or sine widget's own
    pieces, and every piece it shares, to quadrature.
    """
    lit = [w for w in tf.widgets if w.opacity > 0]
    nonlinear = {"gaussian", "sine_bands"}
    if tf.emission == "paper":
        return any(w.kind not in nonlinear for w in lit), any(w.kind in nonlinear for w in lit)
    ramp = False
    quadrature = any(w.color_ramp is not None and w.kind in nonlinear for w in lit)
    for k, first in enumerate(lit):
        for second in lit[k + 1:]:
            a, b = first.region(), second.region()
            if a[0] <= b[1] and b[0] <= a[1] and a[2] <= b[3] and b[2] <= a[3]:
                if {first.kind, second.kind} & nonlinear or first.color_ramp or second.color_ramp:
                    quadrature = True
                else:
                    ramp = True
    return ramp, quadrature


def ramp_single(tf: TransferFunction) -> bool:
    """Whether a piece one linear widget with a colour ramp lights can occur (weighted emission):
    its colour takes the 1D weights of a linear colour (``RAMP_SINGLE``, which needs the F/B table)."""
    nonlinear = {"gaussian", "sine_bands"}
    return tf.emission != "paper" and any(w.opacity > 0 and w.color_ramp is not None and w.kind not in nonlinear
                                          for w in tf.widgets)


def color_ramp_values(tf: TransferFunction) -> dict:
    """The ``wramp``, ``cramp_s`` and ``cramp_rgb`` uniforms (every widget's knots, one after another)."""
    rows, knots, colors = [], [], []
    for widget in tf.widgets:
        ramp = widget.color_ramp
        rows.append((len(knots), 0 if ramp is None else len(ramp.s), 0.0, 0.0))
        if ramp is not None:
            knots += list(ramp.s)
            colors += [(*rgb, 0.0) for rgb in ramp.rgb]
    return {"wramp": rows, "cramp_s": knots, "cramp_rgb": colors}


def widget_parameters(widget) -> tuple:
    """The widget's ``wparam`` row (its layout per type: addon/shaders/widgets.glsl)."""
    if widget.kind == "gaussian":
        return (*widget.center, *widget.sigma)
    if widget.is_banded:
        return (widget.period, widget.phase, widget.h, 0.0)
    if widget.kind in ("trapezoid", "tent"):
        return (*widget.top, 0.0, 0.0)
    if widget.kind == "ramp":
        lo, base, slope = widget.line()
        return (float(widget.axis == "g"), base, slope, lo)
    return (0.0, 0.0, 1.0, 1.0)


def _power_of_two(n: int, floor: int) -> int:
    return max(floor, 1 << max(0, int(n) - 1).bit_length())


def program_defines(tf: TransferFunction, mode: str, view, *, max_pieces: int = MIN_PIECES,
                    n_parts: int = 10, approx_error: float | None = None) -> dict:
    """The ``#define``\\ s of the pass for a transfer function, mode and view ({} if nothing can show)."""
    defines = {"MODE_" + {"analytic": "ANALYTIC", "approx": "APPROX", "1d": "1D"}[mode]: True,
               "CELLS_PER_ROW": interface.CELLS_PER_ROW, "CELL_TEXELS": interface.CELL_TEXELS}
    needs_table = mode in ("approx", "1d")
    if mode in ("analytic", "approx"):
        if not tf.widgets:
            return {}
        defines["N_WIDGETS"] = len(tf.widgets)
        defines["WIDGET_TYPES"] = [WIDGET_CODE[w.kind] for w in tf.widgets]
        defines.update({WIDGET_CODE_NAME[kind]: code for kind, code in WIDGET_CODE.items()})
        if tf.emission == "paper":
            defines["EMISSION_PAPER"] = True
        if mode == "analytic":
            defines["MAX_PIECES"] = max_pieces
            ramp, quadrature = piece_branches(tf)
            if ramp:
                defines["PIECE_RAMP"] = True
                needs_table = True
            if quadrature:
                defines["PIECE_QUADRATURE"] = True
            if ramp_single(tf):
                defines["RAMP_SINGLE"] = True
                needs_table = True
        else:
            defines["MAX_PARTS"] = _power_of_two(n_parts, 64)
            if approx_error is not None:   # each segment its own parts (integrate.glsl, approx_parts)
                defines.update(APPROX_ERROR=True, MAX_PARTS=APPROX_MAX_PARTS)
        if len(tf.widgets) <= MAX_MASK_WIDGETS:
            defines["WIDGET_MASK"] = True
        knots = sum(len(w.color_ramp.s) for w in tf.widgets if w.color_ramp is not None)
        if knots:
            defines.update(COLOR_RAMP=True, N_CRAMP=knots)
    else:
        defines["N_KNOTS"] = len(tf.transfer1d.s)
    if needs_table:
        defines.update(NEEDS_FB_TABLE=True, FB_N=tables.RAMP.shape[0], FB_K=float(tables.RAMP.params["k"]))
    if not tf.shading.is_identity:
        defines["SHADING"] = True
    if tf.silhouette_power > 0:
        defines["SILHOUETTE"] = True
    if view.is_ortho:
        defines["ORTHO"] = True
    if getattr(view, "has_depth", False):
        defines["SCENE_DEPTH_CLIP"] = True
    if getattr(view, "view_range", None) is not None:
        defines["VIEW_RANGE"] = True
    return defines


def max_pieces(tf: TransferFunction, boxes, keep, hits=None) -> int:
    """An upper bound on the analytic pieces of any segment through the kept cells.

    A segment's pieces end at its region crossings (2 per widget) and, for
    bands, at each peak, band edge or half-way point it passes: at most 3 per
    period of the s range it covers inside the widget's s range, plus the two
    partial periods at its ends. The bound is over the largest s range of a
    kept cell that the widget can see.
    """
    s_min, s_max = boxes[0], boxes[1]
    total = 1
    for widget, hit in zip(tf.widgets, widget_hits(boxes, tf) if hits is None else hits):
        total += 2 + len(widget.s_breaks())
        if widget.is_banded:
            sel = hit & keep
            if sel.any():
                lo, hi = widget.region()[:2]
                span = float(np.max(np.minimum(s_max[sel], hi) - np.maximum(s_min[sel], lo)))
                periods = max(span, 0.0) / widget.period
                if not periods <= MAX_PIECES_LIMIT:   # also inf and NaN: beyond any loop
                    return 2 * MAX_PIECES_LIMIT
                total += 3 * (int(np.ceil(periods)) + 2)
    return total


# ---------------------------------------------------------------------------

@dataclass
class _OrderView:
    """A view as the visibility order sees it: in the mesh's own frame."""

    position: np.ndarray
    forward: np.ndarray
    is_ortho: bool

    def basis(self):
        return self.forward, None, None


def _affine(model) -> tuple:
    M = np.eye(4) if model is None else np.asarray(model, np.float64).reshape(4, 4)
    A, t = M[:3, :3], M[:3, 3]
    det = np.linalg.det(A)
    if not np.isfinite(det) or abs(det) < 1e-300:
        raise PlanError("the object's transform is singular (a zero scale): nothing to draw")
    return A, t, np.linalg.inv(A)


class FramePlanner:
    """A mesh prepared once, planned for any transfer function, mode, view and transform.

    Parameters
    ----------
    mesh : TetMesh
        In its own frame; ``model`` (a 4x4 object-to-world matrix) places it.
    order : {"mpvo", "centroid"}
        The visibility order (`bivar.core.visibility`).
    """

    def __init__(self, mesh, order: str = "mpvo", cells: CellTable | None = None):
        self.order_method = "mpvo"
        self.set_order(order)
        self.mesh = mesh
        self.cells = cells if cells is not None else prepare_cells(mesh)
        self._order_key = None
        self._order = np.zeros(0, np.int64)
        self._order_info = OrderInfo(order, False)
        self._cull_key = None
        self._keep = self._mask = None
        self._pieces = MIN_PIECES
        self._texture_key = None     # what the backend holds now
        self._n_instances = 0
        self._bbox_key = self._bbox = None
        self._rays = None
        self._ray_mask_key = None    # the mask the ray backend holds now
        self._eye_key = self._eye_cell = None
        self._face_bounds_key = self._face_bounds = None   # `bivar.plan.rays.face_bounds` of the last view
        self._region_faces = (None, None)   # (rect, its `faces_for_rect`) of the last region of that view
        self._bounds = None
        self._extent = None     # the mesh's MeshExtent (check_ranges), read once
        self._approx_key = self._approx_capped = None
        self._units_key = self._units = None
        self._footprints = None   # `footprint_sample`

    @property
    def rays(self) -> RayTables:
        """The ray caster's per-mesh tables, built on first use and kept (views, widget edits, frames)."""
        if self._rays is None:
            self._rays = build_ray_tables(self.cells)
        return self._rays

    @property
    def setup_seconds(self) -> float:
        return self.cells.seconds

    def for_step(self, mesh, cells: CellTable) -> "FramePlanner":
        """A planner of `mesh`, a time series' next step, from `cells` (this planner's table's
        `CellTable.with_fields`): where they share this table's geometry and drawable cells, the visibility
        order (which depends on nothing else) is kept, so the step's first frame of an unchanged view sorts
        nothing; the rest is planned anew."""
        step = FramePlanner(mesh, order=self.order_method, cells=cells)
        if cells._geometry is self.cells._geometry and np.array_equal(cells.drawable, self.cells.drawable):
            step._order_key, step._order, step._order_info = self._order_key, self._order, self._order_info
        return step

    def set_order(self, method: str):
        """Switch the visibility order method (the next plan re-sorts)."""
        if method not in ORDERS:
            raise ValueError(f"unknown visibility order {method!r}; expected one of {', '.join(ORDERS)}")
        if method != self.order_method:
            self.order_method = method
            self._order_key = None

    def invalidate(self):
        """Forget what the backend holds (it lost its cell texture and ray buffers)."""
        self._texture_key = None
        self._ray_mask_key = None

    # ------------------------------------------------------------------ steps
    def _cull(self, tf, mode, stats):
        clock = time.perf_counter()
        if mode == "1d":
            key = ("1d", tuple(map(tuple, tf.transfer1d.support_intervals())))
        else:
            key = (mode, tuple((w.region(), w.opacity > 0, getattr(w, "period", None)) for w in tf.widgets))
        if key != self._cull_key:
            if mode == "1d":
                self._keep = boxes_visible(self.cells.boxes, tf, mode) & self.cells.drawable
                self._mask, self._pieces = None, MIN_PIECES
            else:
                # One test per widget gives the culling, the per-cell widget masks and the piece bound.
                hits = widget_hits(self.cells.boxes, tf)
                seen = np.zeros(self.cells.n_cells, bool)
                self._mask = np.zeros(self.cells.n_cells, np.int64)
                for i, hit in enumerate(hits):
                    seen |= hit
                    if i < MAX_MASK_WIDGETS:   # more widgets than mask bits: no mask (WIDGET_MASK undefined)
                        self._mask |= hit.astype(np.int64) << i
                self._keep = seen & self.cells.drawable
                self._pieces = (_power_of_two(max_pieces(tf, self.cells.boxes, self._keep, hits), MIN_PIECES)
                                if mode == "analytic" else MIN_PIECES)
            self._cull_key = key
        stats.seconds["cull"] = time.perf_counter() - clock
        return key

    def _sort(self, view, to_local, t, stats, preview=False):
        clock = time.perf_counter()
        eye = to_local @ (np.asarray(view.position, float) - t)
        forward = to_local @ np.asarray(view.forward, float)
        forward /= np.linalg.norm(forward)
        local = _OrderView(eye, forward, view.is_ortho)
        key = (tuple(np.round(eye, 12)), tuple(np.round(forward, 12)) if view.is_ortho else (), view.is_ortho,
               self.order_method)
        if preview and self._order_key is not None and self._order_key[2:] == key[2:]:
            # A preview keeps the last order while the view has turned less than
            # PREVIEW_TURN about the mesh (no sort, no re-pack): an approximate
            # picture, replaced by the exact one.
            centre = self.cells.origin
            before = np.asarray(self._order_key[1] if view.is_ortho else self._order_key[0]) - (0 if view.is_ortho else centre)
            now = forward if view.is_ortho else eye - centre
            cos = float(before @ now) / (np.linalg.norm(before) * np.linalg.norm(now) or 1.0)
            if cos >= np.cos(np.radians(PREVIEW_TURN)):
                stats.resorted, stats.order_stale = False, True
                stats.seconds["sort"] = time.perf_counter() - clock
                return self._order_key
        stats.resorted = key != self._order_key
        if stats.resorted:
            self._order, self._order_info = visibility_order(
                self.mesh, local, self.order_method, cells=np.nonzero(self.cells.drawable)[0],
                adjacency=self.cells.adjacency if self.order_method != "centroid" else None,
                centroids=self.cells.centroids)
            self._order_key = key
        stats.seconds["sort"] = time.perf_counter() - clock
        return key

    def _in_region(self, view, A, t, order_key):
        """Cells whose projected outline can reach the view's region; None for the whole image.

        A tile (render tiles, viewport refinement) then draws only its own
        cells: the vertex stage runs for all instances, wherever they land.
        """
        x0, y0, w, h = view.rect
        if (x0, y0, w, h) == (0, 0, view.width, view.height):
            return None
        key = (order_key, A.tobytes(), t.tobytes(), view.proj, view.shift, view.width, view.height)
        if key != self._bbox_key:
            m = self.cells.n_cells
            forward, right, up = (np.asarray(v, np.float32) for v in view.basis())
            M = np.asarray(A, np.float32)
            shift = (A @ self.cells.origin + t - np.asarray(view.position)).astype(np.float32)
            world = self.cells.records[:, :12].reshape(m, 4, 3) @ M.T + shift     # eye-relative world
            depth, x, y = world @ forward, world @ right, world @ up
            sx, sy = view.proj
            if view.is_ortho:
                px, py = x * sx, y * sy
                behind = np.zeros(m, bool)
            else:
                near = 2e-6 * self.cells.diagonal * float(np.linalg.norm(A, 2))
                behind = (depth <= near).any(axis=1)
                safe = np.where(depth > near, depth, 1.0)
                px, py = x * sx / safe, y * sy / safe
            cx, cy = view.ndc_shift   # pixel NDC = the centred view's - 2 shift
            px, py = (px - cx + 1.0) * (0.5 * view.width), (py - cy + 1.0) * (0.5 * view.height)
            lo_x, hi_x, lo_y, hi_y = px.min(axis=1), px.max(axis=1), py.min(axis=1), py.max(axis=1)
            inf = np.float32(np.inf)
            lo_x[behind], lo_y[behind], hi_x[behind], hi_y[behind] = -inf, -inf, inf, inf
            self._bbox, self._bbox_key = (lo_x, hi_x, lo_y, hi_y), key
        lo_x, hi_x, lo_y, hi_y = self._bbox
        margin = 2.0   # pixels: the vertex stage widens outlines by 1/32 px
        return (hi_x >= x0 - margin) & (lo_x <= x0 + w + margin) & (hi_y >= y0 - margin) & (lo_y <= y0 + h + margin)

    def _texture(self, key, tf, mode, defines, region, stats):
        clock = time.perf_counter()
        stats.reuploaded = key != self._texture_key
        table = None
        if stats.reuploaded:
            keep = self._keep if region is None else self._keep & region
            order = self._order[keep[self._order]]
            n = len(order)
            rows = max(1, -(-n // interface.CELLS_PER_ROW))
            table = np.zeros((rows * interface.CELLS_PER_ROW, interface.CELL_TEXELS * 4), np.float32)
            table[:n, :interface.FLOATS_PER_CELL] = self.cells.records[order]
            if "WIDGET_MASK" in defines:
                table[:n, interface.FLOATS_PER_CELL] = self._mask[order]
            table = table.reshape(rows, -1)
            self._n_instances = n
            self._texture_key = key
        stats.seconds["pack"] = time.perf_counter() - clock
        return table

    def _uniforms(self, tf, view: View, mode, n_parts, defines, A, t, to_local, rays=None, brick=None,
                  approx_error=None) -> np.ndarray:
        forward, right, up = view.basis()
        eye_cell = to_local @ (np.asarray(view.position, float) - t) - self.cells.origin
        sx, sy = view.proj
        x0, y0, w, h = view.rect
        sh = tf.shading
        values = {
            "eye": eye_cell, "forward": forward, "right": right, "up": up,
            "proj": (sx, sy, 1.0 / sx, 1.0 / sy),
            "viewport": (view.width, view.height, view.depth_scale, 0.0),
            # clip x of the full image -> of the region: x' = x W/w + (W - 2 x0)/w - 1 (times clip w)
            "tile": (view.width / w, view.height / h, (view.width - 2.0 * x0) / w - 1.0,
                     (view.height - 2.0 * y0) / h - 1.0),
            "origin": (x0, y0, *view.ndc_shift),
            # Packed by columns: the shader's mat3(c0, c1, c2) is then the matrix itself.
            "to_local": np.pad(to_local.T, ((0, 0), (0, 1))), "to_world": np.pad(A.T, ((0, 0), (0, 1))),
            "shading": (sh.ambient, sh.diffuse, sh.specular, sh.shininess),
            "misc": (1e-6 * self.cells.diagonal * float(np.linalg.norm(A, 2)), tf.unit_distance,
                     tf.silhouette_power, n_parts),
        }
        # The pixel rays from near the mesh, in float64: the fragment stage's float32
        # then errs by eps times a cell's distance from this plane, not from the eye
        # (which a ray grazing a boundary face, or a shading normal that nearly
        # cancels, magnifies by 1/slope: up to 2e-4 on the samples at 512^2).
        # Perspective: ray(x, y) = eye + (depth + z) (forward + x right/sx + y up/sy);
        # orthographic: eye + x right/sx + y up/sy + (depth + z) forward.
        eye_w, fwd = np.asarray(view.position, float), np.asarray(forward, float)
        depth = float(fwd @ (A @ self.cells.origin + t - eye_w))
        kx, ky = (1.0 / sx, 1.0 / sy) if view.is_ortho else (depth / sx, depth / sy)
        # A lens shift moves the pixel grid's centre to NDC (cx, cy) of the centred view.
        cx, cy = view.ndc_shift
        centre = eye_w + depth * fwd + cx * kx * np.asarray(right, float) + cy * ky * np.asarray(up, float)
        values["ray_c0"] = (*(to_local @ (centre - t) - self.cells.origin), depth)
        # Per half pixel (camera_ray.glsl): x = (2 px - width) / width exactly.
        values["ray_a"] = kx / view.width * (to_local @ np.asarray(right, float))
        values["ray_b"] = ky / view.height * (to_local @ np.asarray(up, float))
        if "SCENE_DEPTH_CLIP" in defines:
            rows = np.asarray(view.clip_rows, float)
            # For world points relative to the eye, as the fragment stage has them.
            values["clip_z"] = (*rows[0, :3], rows[0, 3] + rows[0, :3] @ view.position)
            values["clip_w"] = (*rows[1, :3], rows[1, 3] + rows[1, :3] @ view.position)
            values["depth_map"] = (*getattr(view, "depth_map", (2.0, -1.0)), 0.0, 0.0)
        if "VIEW_RANGE" in defines:
            values["view_range"] = (*view.view_range, 0.0, 0.0)
        if "N_WIDGETS" in defines:
            values["wcolor"] = [(*w.color, w.opacity) for w in tf.widgets]
            values["wregion"] = [w.region() for w in tf.widgets]
            values["wparam"] = [widget_parameters(w) for w in tf.widgets]
        if "COLOR_RAMP" in defines:
            values.update(color_ramp_values(tf))
        if "APPROX_ERROR" in defines:
            # Every ray through the mesh is a chord of its bounding box, scaled by the transform.
            values["approx"] = (*approx_budget(tf, approx_error, self.cells.diagonal * float(np.linalg.norm(A, 2))),
                                0.0)
            values["wapprox"] = approx_widget_rows(tf)
        if rays is not None:
            values["rays"] = rays
        if "BRICK_BOX" in defines:
            # The brick's half-open box in the cell frame (float64 here, rounded to float32 once,
            # the same numbers in every brick: each midpoint falls in exactly one box).
            values["brick_lo"] = (*(np.asarray(brick.lo, float) - self.cells.origin), 0.0)
            values["brick_hi"] = (*(np.asarray(brick.hi, float) - self.cells.origin), 0.0)
        if "N_KNOTS" in defines:
            values["knot_s"] = np.asarray(tf.transfer1d.s, float)
            values["knot_rgba"] = np.asarray(tf.transfer1d.rgba, float)
        return interface.pack_uniforms(values, defines)

    # ------------------------------------------------------------------ the plan
    def _prepare(self, tf, view, mode, n_parts, model, stats, approx_error=None):
        """What both paths check and derive first: (A, t, A^-1, culling key, defines ({}: nothing to draw))."""
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
        if mode == "1d" and tf.transfer1d is None:
            raise TransferFunctionError("mode 1d needs a 'transfer1d' in the transfer function")
        if mode == "approx" and not 1 <= int(n_parts) <= 1024:
            raise PlanError(f"approx mode takes 1 to 1024 parts per segment, got {n_parts}")
        if mode == "approx" and approx_error is not None:
            approx_budget(tf, approx_error, 1.0)   # the bound's range, checked before any work
        stats.cells_total = self.mesh.n_tets
        A, t, to_local = _affine(model)
        # Input that would overflow float32 in the shaders is refused here, by name, for both backends.
        if self._extent is None:
            self._extent = MeshExtent.of(self.mesh)
        check_ranges(self.mesh, tf, mode, "gl", eye=to_local @ (view.position - t), extent=self._extent)
        cull_key = self._cull(tf, mode, stats)
        stats.max_pieces = self._pieces
        if self._pieces > MAX_PIECES_LIMIT:
            raise PlanError(f"the bands are too dense for the GPU pass: a segment may have up to {self._pieces:,} "
                            f"pieces, over the {MAX_PIECES_LIMIT:,} one fragment integrates; widen the band "
                            "period or use --backend cpu")
        defines = program_defines(tf, mode, view, max_pieces=self._pieces, n_parts=int(n_parts),
                                  approx_error=approx_error if mode == "approx" else None)
        stats.cells_drawn = int(self._keep.sum()) if defines else 0
        if "APPROX_ERROR" in defines:
            key = (cull_key, float(approx_error), float(np.linalg.norm(A, 2)))
            if key != self._approx_key:
                capped = approx_cells_capped(tf, self.cells.boxes, widget_hits(self.cells.boxes, tf), approx_error,
                                             self.cells.diagonal * key[2])
                self._approx_key, self._approx_capped = key, int((capped & self._keep).sum())
            stats.approx_capped_cells = self._approx_capped
        return A, t, to_local, cull_key, defines if stats.cells_drawn else {}

    def plan(self, tf: TransferFunction, view: View, *, mode: str = "analytic", n_parts: int = 10,
             model=None, preview: bool = False, stats: FrameStats | None = None,
             approx_error: float | None = None) -> FramePlan:
        """Plan one frame of `tf` seen by `view`, the mesh placed by `model` (4x4, default identity).

        With `preview`, the last visibility order is kept while the view has
        turned less than `PREVIEW_TURN` degrees (``stats.order_stale``): a
        quick approximate picture, never a final one. With `approx_error` (approx mode) each
        segment takes the parts that keep every pixel within it of the exact image
        (`bivar.core.integrate.approx_parts`, in the shader) instead of `n_parts`.

        Raises
        ------
        TransferFunctionError
            Mode 1d without a 1D transfer function.
        PlanError
            Input the pass cannot draw exactly (too many approx parts, a
            singular transform, more pieces per segment than a fragment may take).
        """
        stats = stats if stats is not None else FrameStats()
        A, t, to_local, cull_key, defines = self._prepare(tf, view, mode, n_parts, model, stats, approx_error)
        if not defines or not stats.cells_drawn:
            return FramePlan({}, 0, None, np.zeros((0, 4), np.float32), view.rect, stats)
        order_key = self._sort(view, to_local, t, stats, preview)
        info = self._order_info
        stats.order, stats.order_exact_graph, stats.cells_in_cycles = info.method, info.exact_graph, info.cells_in_cycles
        region = self._in_region(view, A, t, order_key)
        texture = self._texture((order_key, cull_key, "WIDGET_MASK" in defines,
                                 None if region is None else (view.rect, self._bbox_key)), tf, mode, defines,
                                region, stats)
        uniforms = self._uniforms(tf, view, mode, int(n_parts), defines, A, t, to_local, approx_error=approx_error)
        stats.instances = self._n_instances
        return FramePlan(defines, self._n_instances, texture, uniforms, view.rect, stats)

    # ------------------------------------------------------------------ the ray path
    def choose(self, tf, view: View, *, method: str = "pt", mode: str = "analytic", model=None,
               rays_available: bool = True, cost_model=None, stats: FrameStats | None = None,
               n_parts: int = 10, approx_error: float | None = None, variant=None) -> tuple:
        """(method, why) for a frame: "pt" or "rays" (`bivar.plan.rays.choose_method` for auto).

        With a `cost_model` (`bivar.plan.cost.CostModel`) both paths' times are predicted from the
        frame's features (and what earlier frames of `variant` taught it), auto takes the faster,
        and `stats` gets the features and predictions.
        """
        if mode == "1d" and tf.transfer1d is None:
            return choose_method(method, 0, 0.0, rays_available) if method != "auto" else (
                "pt", "auto: mode 1d without a 1D transfer function")
        predicted = {}
        if cost_model is not None:
            features = self.features(tf, view, mode=mode, n_parts=n_parts, approx_error=approx_error, model=model)
            predicted = {m: cost_model.predict(features, m, mode, variant) for m in ("pt", "rays")
                         if cost_model.knows(m, mode) and (m == "pt" or rays_available)}
            if stats is not None:
                stats.features, stats.predicted = features, predicted
        if method != "auto":
            chosen = choose_method(method, 0, 0.0, rays_available)
        elif cost_model is not None and (trial := cost_model.untried(variant, mode, predicted)) is not None:
            other = "pt" if trial == "rays" else "rays"
            chosen = trial, (f"auto: {trial} once, to learn which path is faster here (predicted {predicted[trial]:.0f} "
                             f"ms; {other} {predicted[other]:.0f} ms, from its last frame)")
        else:
            self._cull(tf, mode, FrameStats())
            A, t, _ = _affine(model)
            chosen = choose_method(method, int(self._keep.sum()), covered_pixels(*self._mesh_bounds(), view, A, t),
                                   rays_available, predicted=predicted)
        if stats is not None:
            stats.predicted_ms = predicted.get(chosen[0], 0.0)
        return chosen

    def footprint_sample(self) -> tuple:
        """`bivar.plan.cost.footprint_sample` of this mesh's cells, made once."""
        if self._footprints is None:
            self._footprints = footprint_sample(self.cells)
        return self._footprints

    def variant(self, tf, n_parts: int = 10, approx_error: float | None = None):
        """What a cost model learns from a frame (`CostModel.observe`) holds for this mesh, transfer function
        and settings: their key."""
        return (id(self), n_parts, approx_error, json.dumps(tf.to_dict(), sort_keys=True))

    def _mesh_bounds(self):
        if self._bounds is None:
            points = np.asarray(self.mesh.points, float)
            self._bounds = (points.min(axis=0), points.max(axis=0)) if len(points) else (np.zeros(3), np.zeros(3))
        return self._bounds

    def features(self, tf, view: View, *, mode: str = "analytic", n_parts: int = 10,
                 approx_error: float | None = None, model=None) -> FrameFeatures:
        """What a frame's cost follows (`bivar.plan.cost`): drawn cells, their fragments, the walk's
        visits, covered pixels, boundary faces and the work per segment."""
        cull_key = self._cull(tf, mode, FrameStats())
        A, t, _ = _affine(model)
        x0, y0, w, h = view.rect
        fragments, visits = covered_fragments(self, view, A, t, self._keep)
        key = (cull_key, mode, int(n_parts), approx_error)
        if key != self._units_key:
            self._units_key, self._units = key, segment_units(self, tf, mode, n_parts, approx_error, self._keep)
        faces = self._entry_faces(view, A, t)
        return FrameFeatures(cells=float(self._keep.sum()), fragments=fragments, visits=visits,
                             pixels=min(covered_pixels(*self._mesh_bounds(), view, A, t), float(w * h)),
                             faces=float(self.rays.n_faces if faces is None else len(faces)), units=self._units)

    def plan_rays(self, tf: TransferFunction, view: View, *, mode: str = "analytic", n_parts: int = 10,
                  model=None, stats: FrameStats | None = None, brick=None, approx_error: float | None = None) -> RayPlan:
        """Plan one frame of the ray caster; the same checks and errors as `plan`. No sort, no per-view pack.

        ``brick`` (a `bivar.core.bricks.Brick`, its box in the mesh's frame): sort-last rendering of
        one brick, the walk integrating only the segments whose midpoint lies in its box
        (``BRICK_BOX``), as the CPU reference's bricks do.
        """
        stats = stats if stats is not None else FrameStats()
        A, t, to_local, cull_key, defines = self._prepare(tf, view, mode, n_parts, model, stats, approx_error)
        tables = self.rays
        if not defines:
            return RayPlan({}, tables, None, np.zeros((0, 4), np.float32), -1, view.rect, stats)
        defines = dict(defines, RAY_CAST=True)
        if brick is not None:
            defines["BRICK_BOX"] = True
        if texture_shape(tables.n_cells)[1] > 1:
            defines["RAY_LAYERED"] = True   # tables past one texture layer (`bivar.plan.rays.texture_shape`)
        clock = time.perf_counter()
        mask_key = (cull_key, "WIDGET_MASK" in defines)
        mask = None
        if mask_key != self._ray_mask_key:
            keep = self._keep.astype(np.int32)
            mask = keep * self._mask.astype(np.int32) if "WIDGET_MASK" in defines else keep
            self._ray_mask_key = mask_key
        stats.seconds["pack"] = time.perf_counter() - clock
        eye = to_local @ (np.asarray(view.position, float) - t) - self.cells.origin
        eye_cell = -1
        if not view.is_ortho:
            key = tuple(np.round(eye, 12))
            if key != self._eye_key:
                self._eye_key, self._eye_cell = key, tables.locate(eye, 1e-6 * self.cells.diagonal)
            eye_cell = self._eye_cell
        # The entry layers' depth range: the farthest view depth of the mesh; the slacks (a few float32
        # ulps of the mesh's size): a boundary crossing's distance outside its cell, a re-entry behind
        # the exit point, and exits that tie (z is a world distance along the view axis).
        scale = float(np.linalg.norm(A, 2))
        reach = float(np.linalg.norm(A @ self.cells.origin + t - np.asarray(view.position, float))) \
            + 0.5 * self.cells.diagonal * scale
        rays = (1.01 * reach, self._entry_slack(), 1e-5 * self.cells.diagonal * scale,
                1e-7 * self.cells.diagonal * scale)
        uniforms = self._uniforms(tf, view, mode, int(n_parts), defines, A, t, to_local, rays=rays, brick=brick,
                                  approx_error=approx_error)
        faces = self._entry_faces(view, A, t)
        stats.entry_faces = tables.n_faces if faces is None else len(faces)
        return RayPlan(defines, tables, mask, uniforms, eye_cell, view.rect, stats, faces, self._face_bounds)

    def _entry_slack(self) -> float:
        """The entry test's slack (``u_entry_slack``, cell frame): a boundary crossing's distance outside its cell."""
        return 4e-6 * self.cells.diagonal

    def _entry_faces(self, view, A, t):
        """The boundary faces that can reach a pixel centre of the view's region (`RayPlan.faces`); the entry
        layers rasterize those only. llvmpipe's vertex stage and set-up cost 6-8 ms per layer for the Blunt
        Fin's 13,536 faces whatever the pixels: a tile's (viewport and render tiles) reach few of them, and
        a preview's pixel centres miss the faces smaller than its pixels (96x54: 8,009 drawn). The boxes
        are kept for the view's other tiles."""
        tables = self.rays
        if not tables.n_faces:
            return None
        key = (view.key(), tuple(view.right), tuple(view.up), view.proj, view.shift, view.width, view.height,
               np.asarray(A, float).tobytes(), np.asarray(t, float).tobytes())
        if key != self._face_bounds_key:
            self._face_bounds_key, self._region_faces = key, (None, None)
            self._face_bounds = face_bounds(tables, self.cells.origin, view, A, t, self._entry_slack())
        if self._region_faces[0] != view.rect:   # auto's features and the plan both ask, per frame
            self._region_faces = (view.rect, faces_for_rect(self._face_bounds, view.rect))
        return self._region_faces[1]
