"""The projected-tetrahedra pass on moderngl: ``render_gl`` and ``GLRenderer``.

One instanced draw per frame, one instance per visible cell in back-to-front
order, its 4 faces as 12 vertices from ``gl_VertexID`` (no geometry shader);
the per-cell data (positions, inward face planes, the linear interpolants of
s, g and the per-vertex gradient) are per-instance attributes, gathered in
draw order on the CPU. Only back faces are rasterized (front faces culled), so
each pixel whose ray leaves a cell gets exactly one fragment for that cell,
also with the camera inside it; the fragment shader (``shaders/``) computes the
segment and its integral exactly as the CPU reference does, in float32, and
blends it with (ONE, ONE_MINUS_SRC_ALPHA) into an RGBA32F target.
"""
from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field

import numpy as np

from ..core.camera import Camera
from ..core.errors import BivarError
from ..core import tables
from ..core.integrate import MODES
from ..core.transfer import TransferFunction, TransferFunctionError, cell_value_boxes, visible_cells
from ..core.visibility import ORDERS, cell_adjacency, cell_centroids, visibility_order
from ..shaderlib import ShaderError, assemble
from .context import Active, shared_context

_FACE_VERTS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]], dtype=np.int64)
_WIDGET_CODE = {"box": 0, "gaussian": 1, "triangle_bands": 2, "sine_bands": 3}
_FLOATS_PER_CELL = 48
_ATTRS = ["c_pos0", "c_pos1", "c_pos2", "c_plane0", "c_plane1", "c_plane2", "c_plane3",
          "c_s", "c_g", "c_nx", "c_ny", "c_nz"]
PREAMBLE = "#version 330 core"
MAX_MASK_WIDGETS = 31


class GLRenderError(BivarError):
    """Input the GL pass cannot render (limits of the context, unsupported settings)."""


@dataclass
class GLStats:
    """What a GL frame did and where its time went (seconds)."""

    cells_total: int = 0
    cells_drawn: int = 0
    order: str = ""
    order_exact_graph: bool = False
    cells_in_cycles: int = 0
    resorted: bool = False
    seconds: dict = field(default_factory=dict)

    @property
    def cells_culled(self) -> int:
        return self.cells_total - self.cells_drawn

    @property
    def frame(self) -> float:
        return sum(self.seconds.values())


# ---------------------------------------------------------------------------
# Per-cell data (numpy, once per mesh)

def cell_records(mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-cell instance data (m, 48) float32, the origin it is relative to, and the drawable mask.

    Layout per cell (12 vec4): positions P0..P3 packed in 3 vec4 (cells with
    negative orientation get vertices 2 and 3 swapped, so the faces' winding
    is outward); 4 inward face planes ``(n, w)`` with ``n.x + w >= 0`` inside,
    ``n`` the unit normal of the face's canonical plane (from its vertices
    sorted by global index, as in ``raycast.py``, so the two cells of a face
    store exactly negated planes); and the linear functions ``(grad, value at
    P0)`` of s, g and the three components of the per-vertex gradient
    (anchored at the cell's own vertex, so evaluating them never cancels:
    the gradient's direction near a zero of it stays accurate).
    Coordinates are relative to the bounding-box centre.
    """
    points = np.asarray(mesh.points, np.float64)
    origin = 0.5 * (points.min(axis=0) + points.max(axis=0)) if len(points) else np.zeros(3)
    p = points - origin
    tets = np.asarray(mesh.tets, np.int64).copy()
    m = len(tets)
    e = p[tets[:, 1:]] - p[tets[:, :1]]
    det = np.linalg.det(e) if m else np.zeros(0)
    flip = det < 0
    tets[flip, 2], tets[flip, 3] = tets[flip, 3].copy(), tets[flip, 2].copy()
    pos = p[tets]                                               # (m, 4, 3)

    tri = np.sort(tets[:, _FACE_VERTS], axis=2)                 # canonical face vertex order
    pa, pb, pc = p[tri[..., 0]], p[tri[..., 1]], p[tri[..., 2]]
    n = np.cross(pb - pa, pc - pa)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    ok = np.all(norm[..., 0] > 0, axis=1)
    n = n / np.where(norm > 0, norm, 1.0)
    lead = np.where(n[..., 0] != 0, np.sign(n[..., 0]), np.where(n[..., 1] != 0, np.sign(n[..., 1]), np.sign(n[..., 2])))
    n = n * np.where(lead == 0, 1.0, lead)[..., None]           # lexicographically positive, as raycast.py
    w = -np.einsum("mfc,mfc->mf", n, pa)
    opp = np.einsum("mfc,mfc->mf", n, pos) + w                  # vertex f is opposite face f
    inward = np.where(opp > 0, 1.0, -1.0)
    ok &= np.all(opp != 0, axis=1)
    planes = np.concatenate([n * inward[..., None], (w * inward)[..., None]], axis=-1)  # (m, 4, 4)

    edges = np.transpose(pos[:, 1:] - pos[:, :1], (0, 2, 1))
    inv = np.zeros((m, 3, 3))
    good = ok & (np.abs(det) > 0) & ~np.asarray(mesh.degenerate, bool)
    if good.any():
        inv[good] = np.linalg.inv(edges[good])
    fields = np.concatenate([np.asarray(mesh.scalar, np.float64)[:, None], np.asarray(mesh.gmag, np.float64)[:, None],
                             np.asarray(mesh.gradient, np.float64)], axis=1)   # (n, 5)
    vals = fields[tets]                                         # (m, 4, 5)
    # f(x) = f0 + (inv (x - p0)) . (f123 - f0)  =>  grad = inv^T (f123 - f0)
    grad = np.einsum("mji,mjk->mik", inv, vals[:, 1:] - vals[:, :1])          # (m, 3, 5)
    value0 = vals[:, 0]   # the values at P0: fields are evaluated as f0 + grad . (x - P0)
    lin = np.concatenate([np.transpose(grad, (0, 2, 1)), value0[..., None]], axis=-1)  # (m, 5, 4)

    rec = np.concatenate([pos.reshape(m, 12), planes.reshape(m, 16), lin.reshape(m, 20)], axis=1)
    drawable = good & np.all(np.isfinite(rec), axis=1)
    return np.ascontiguousarray(rec, dtype=np.float32), origin, drawable


def widget_masks(boxes, tf: TransferFunction) -> np.ndarray:
    """(m,) int32: bit i set where widget i's support box meets the cell's (s, g) box.

    The same conservative test as :func:`bivar.core.transfer.visible_cells`,
    per widget; the fragment stage skips the widgets whose bit is clear.
    """
    s_min, s_max, g_min, g_max = boxes
    mask = np.zeros(len(s_min), np.int64)
    for i, widget in enumerate(tf.widgets):
        if widget.opacity == 0:
            continue
        r_s_lo, r_s_hi, r_g_lo, r_g_hi = widget.region()
        hit = (s_max >= r_s_lo) & (s_min <= r_s_hi) & (g_max >= r_g_lo) & (g_min <= r_g_hi)
        mask |= hit.astype(np.int64) << i
    return mask.astype(np.int32)


# ---------------------------------------------------------------------------
# Programs

def widget_uniforms(tf: TransferFunction) -> tuple:
    """The widget arrays of widgets.glsl: ``u_wcolor``, ``u_wregion``, ``u_wparam`` rows."""
    colors, regions, params = [], [], []
    for w in tf.widgets:
        colors.append((*w.color, w.opacity))
        regions.append(w.region())
        if w.kind == "gaussian":
            params.append((*w.center, *w.sigma))
        elif w.is_banded:
            params.append((w.period, w.phase, w.h, 0.0))
        else:
            params.append((0.0, 0.0, 1.0, 1.0))
    return colors, regions, params


def piece_branches(tf: TransferFunction) -> tuple:
    """Which analytic piece branches a transfer function can reach: (ramp, quadrature).

    With weighted emission a piece that one widget lights is closed-form
    whatever the widget; only pieces that several widgets share (their
    support boxes overlap) need the F/B ramp (all linear) or quadrature (some
    Gaussian or sine). Paper emission needs them for single widgets too.
    """
    lit = [w for w in tf.widgets if w.opacity > 0]
    nonlinear = {"gaussian", "sine_bands"}
    if tf.emission == "paper":
        return any(w.kind not in nonlinear for w in lit), any(w.kind in nonlinear for w in lit)
    ramp = quadrature = False
    for k, first in enumerate(lit):
        for second in lit[k + 1:]:
            a, b = first.region(), second.region()
            if a[0] <= b[1] and b[0] <= a[1] and a[2] <= b[3] and b[2] <= a[3]:
                if first.kind in nonlinear or second.kind in nonlinear:
                    quadrature = True
                else:
                    ramp = True
    return ramp, quadrature


def program_defines(tf: TransferFunction, mode: str, camera: Camera) -> dict:
    """The ``#define``\\ s of the fragment program for a transfer function, mode and camera."""
    defines = {"MODE_" + {"analytic": "ANALYTIC", "approx": "APPROX", "1d": "1D"}[mode]: True}
    widgets = [w for w in tf.widgets]
    needs_table = mode in ("approx", "1d")
    if mode in ("analytic", "approx"):
        if not widgets:
            return {"EMPTY": True}
        defines["N_WIDGETS"] = len(widgets)
        defines["WIDGET_TYPES"] = [_WIDGET_CODE[w.kind] for w in widgets]
        if tf.emission == "paper":
            defines["EMISSION_PAPER"] = True
        if mode == "analytic":
            ramp, quadrature = piece_branches(tf)
            if ramp:
                defines["PIECE_RAMP"] = True
                needs_table = True
            if quadrature:
                defines["PIECE_QUADRATURE"] = True
    else:
        defines["N_KNOTS"] = len(tf.transfer1d.s)
    if needs_table:
        defines.update(NEEDS_FB_TABLE=True, FB_N=tables.RAMP.shape[0], FB_K=float(tables.RAMP.params["k"]))
    if not tf.shading.is_identity:
        defines["SHADING"] = True
    if tf.silhouette_power > 0:
        defines["SILHOUETTE"] = True
    if mode in ("analytic", "approx") and len(widgets) <= MAX_MASK_WIDGETS:
        defines["WIDGET_MASK"] = True
    if camera.is_ortho:
        defines["ORTHO"] = True
    return defines


CELLS_PER_ROW = 1024
CELL_TEXELS = 13


def build_sources(defines: dict, cells: str = "attributes") -> tuple:
    vdefs = {k: defines[k] for k in ("ORTHO", "WIDGET_MASK") if k in defines}
    if cells == "texture":
        vdefs["CELLS_PER_ROW"] = CELLS_PER_ROW
        vert = assemble("texture_pt.vert", preamble=PREAMBLE, defines=vdefs)
    else:
        vert = assemble("moderngl_pt.vert", preamble=PREAMBLE, defines=vdefs)
    frag = assemble("moderngl_pt.frag", preamble=PREAMBLE, defines=defines)
    return vert, frag


def _compile(ctx, vert, frag):
    try:
        return ctx.program(vertex_shader=vert.text, fragment_shader=frag.text)
    except Exception as error:  # moderngl.Error: the compiler log
        message = str(error)
        # moderngl titles each stage's log "vertex_shader" / "fragment_shader".
        parts = message.split("fragment_shader")
        explained = vert.explain(parts[0]) + "".join("fragment_shader" + frag.explain(p) for p in parts[1:])
        raise ShaderError("GLSL compile/link failed:\n" + explained) from None


# ---------------------------------------------------------------------------

class GLRenderer:
    """A mesh uploaded once, rendered for any transfer function, mode and camera.

    The visibility order is recomputed only when the view (eye, target, up,
    projection type) or the set of visible cells changes; the instance buffer
    is re-gathered only then.

    Parameters
    ----------
    mesh : TetMesh
    order : {"mpvo", "levels", "centroid"}
        Visibility order (:mod:`bivar.core.visibility`): MPVO topological sort
        with farthest-ready-first tie breaking and a safe centroid fallback for
        cycles; its vectorized level-by-level variant; or plain centroid
        sorting (what VTK does).
    cells : {"attributes", "texture"}
        Where the vertex stage reads the per-cell data: per-instance vertex
        attributes (moderngl), or a float texture indexed by ``gl_InstanceID``
        (``shaders/iface_cells_texture.vert.glsl``; the layout Blender's gpu
        module can use, limited to 1024 * GL_MAX_TEXTURE_SIZE cells).
    context : moderngl.Context, optional
        Default: one shared standalone EGL context per process.
    """

    def __init__(self, mesh, *, order: str = "mpvo", cells: str = "attributes", context=None):
        if order not in ORDERS:
            raise ValueError(f"unknown visibility order {order!r}; expected one of {', '.join(ORDERS)}")
        if cells not in ("attributes", "texture"):
            raise ValueError(f"unknown cell data source {cells!r}; expected 'attributes' or 'texture'")
        self.mesh = mesh
        self.order_method = order
        self.cells = cells
        self._cell_tex = None
        self._sorted = np.zeros((0, _FLOATS_PER_CELL), np.float32)
        self.ctx = context if context is not None else shared_context()
        self._active = Active(self.ctx)
        clock = time.perf_counter()
        self.records, self.origin, self.drawable = cell_records(mesh)
        self.centroids = cell_centroids(mesh)
        self._adjacency = None
        self.setup_seconds = time.perf_counter() - clock
        self._programs = {}
        self._fbo = None
        self._fbo_size = None
        self._fb_tex = None
        self._vbo = None
        self._mask_vbo = None
        self._mask_key = None
        self._boxes = None
        self._order_cells = np.zeros(0, np.int64)
        self._view_key = None
        self._n_instances = 0
        self.check_finite = True
        self._check_limits()

    # ------------------------------------------------------------------ limits
    def _check_limits(self):
        n = int(self.drawable.sum())
        if self.cells == "texture":
            with self._active:
                max_size = int(self.ctx.info.get("GL_MAX_TEXTURE_SIZE") or 16384)
            rows = -(-n // CELLS_PER_ROW)
            if CELLS_PER_ROW * CELL_TEXELS > max_size or rows > max_size:
                raise GLRenderError(
                    f"mesh too large for the GL pass: {n:,} cells need a {CELLS_PER_ROW * CELL_TEXELS} x {rows} "
                    f"float texture, over this context's GL_MAX_TEXTURE_SIZE {max_size} (at most "
                    f"{CELLS_PER_ROW * max_size:,} cells); render a sub-region or a decimated mesh, "
                    "use cells='attributes', or --backend cpu")
        nbytes = n * _FLOATS_PER_CELL * 4
        limit = 2 ** 31 - 1
        if nbytes > limit:
            raise GLRenderError(
                f"mesh too large for the GL pass: {n:,} cells need {nbytes / 2**20:,.0f} MiB of per-cell "
                f"data, over the {limit / 2**20:,.0f} MiB a single GL buffer may hold here; "
                "render a sub-region (or a decimated mesh), or use --backend cpu")

    def _check_tf_limits(self, tf, mode):
        if not hasattr(self, "_max_uniform_vectors"):
            with self._active:
                self._max_uniform_vectors = int(self.ctx.info.get("GL_MAX_FRAGMENT_UNIFORM_VECTORS") or 0)
        max_vec = self._max_uniform_vectors or 224  # GL 3.3's minimum (1024 components) when unknown
        need = 3 * len(tf.widgets) if mode != "1d" else 2 * len(tf.transfer1d.s)
        if need + 16 > max_vec:
            raise GLRenderError(f"transfer function too large for this GL context: needs {need} uniform vectors, "
                                f"the fragment stage has {max_vec}; use fewer widgets / knots, or --backend cpu")

    # ------------------------------------------------------------------ pieces
    def program(self, tf, mode, camera):
        defines = program_defines(tf, mode, camera)
        key = json.dumps(defines, sort_keys=True)
        if key not in self._programs:
            if defines.get("EMPTY"):
                self._programs[key] = None
            else:
                vert, frag = build_sources(defines, self.cells)
                with self._active:
                    self._programs[key] = _compile(self.ctx, vert, frag)
        return self._programs[key], defines

    def _table(self):
        if self._fb_tex is None:
            table = tables.load_table(tables.RAMP)
            with self._active:
                n = table.shape[0]
                max_size = int(self.ctx.info.get("GL_MAX_TEXTURE_SIZE", 16384))
                if n > max_size:
                    raise GLRenderError(f"F/B table of {n} texels exceeds GL_MAX_TEXTURE_SIZE {max_size}")
                tex = self.ctx.texture((n, n), 2, table.tobytes(), dtype="f4")
                tex.filter = (0x2601, 0x2601)  # LINEAR (ramp.glsl: one bilinear fetch)
                tex.repeat_x = tex.repeat_y = False
                self._fb_tex = tex
        return self._fb_tex

    def _framebuffer(self, width, height):
        if self._fbo_size != (width, height):
            with self._active:
                max_size = int(self.ctx.info.get("GL_MAX_RENDERBUFFER_SIZE", 16384))
                if max(width, height) > max_size:
                    raise GLRenderError(f"image {width}x{height} exceeds this context's largest target ({max_size})")
                # New before old: moderngl re-binds the previous framebuffer after
                # making one, which must still exist (else GL_INVALID_OPERATION).
                old = (self._fbo, getattr(self, "_color", None))
                self._color = self.ctx.texture((width, height), 4, dtype="f4")
                self._fbo = self.ctx.framebuffer(color_attachments=[self._color])
                self._fbo.use()
                # moderngl re-binds the framebuffer bound before, which another
                # renderer may have released (harmless GL_INVALID_OPERATION).
                _ = self.ctx.error
                for obj in old:
                    if obj is not None:
                        obj.release()
                self._fbo_size = (width, height)
        return self._fbo

    def adjacency(self):
        if self._adjacency is None:
            self._adjacency = cell_adjacency(self.mesh, self.drawable & ~np.asarray(self.mesh.degenerate, bool))
        return self._adjacency

    def _order(self, camera, keep, stats):
        view = (tuple(camera.position), tuple(camera.target), tuple(camera.up), camera.is_ortho,
                hashlib.sha1(np.packbits(keep).tobytes()).hexdigest(), self.order_method)
        stats.resorted = view != self._view_key
        if not stats.resorted:
            stats.seconds["sort"] = 0.0
            stats.seconds["upload"] = 0.0
            return
        clock = time.perf_counter()
        cells = np.nonzero(keep)[0]
        order, info = visibility_order(self.mesh, camera, self.order_method, cells=cells,
                                       adjacency=self.adjacency() if self.order_method != "centroid" else None,
                                       centroids=self.centroids)
        self._order_info = info
        stats.seconds["sort"] = time.perf_counter() - clock
        clock = time.perf_counter()
        data = self.records[order]
        if self.cells == "texture":
            self._sorted = data
            self._upload_cells(np.zeros(len(order), np.int32))
            self._n_instances = len(order)
            self._order_cells = order
            self._view_key = view
            self._mask_key = None
            stats.seconds["upload"] = time.perf_counter() - clock
            return
        with self._active:
            if self._vbo is None or self._vbo.size < max(data.nbytes, 16):
                if self._vbo is not None:
                    self._vbo.release()
                self._vbo = self.ctx.buffer(reserve=max(data.nbytes, 16))
            if data.nbytes:
                self._vbo.write(data.tobytes())
        self._n_instances = len(order)
        self._order_cells = order
        self._view_key = view
        self._mask_key = None
        stats.seconds["upload"] = time.perf_counter() - clock

    def _masks(self, tf, stats):
        key = (self._view_key, tuple((w.region(), w.opacity > 0) for w in tf.widgets))
        if key == self._mask_key:
            return
        clock = time.perf_counter()
        if self._boxes is None:
            self._boxes = cell_value_boxes(self.mesh)
        data = widget_masks(self._boxes, tf)[self._order_cells]
        if self.cells == "texture":
            self._upload_cells(data)
            self._mask_key = key
            stats.seconds["upload"] = stats.seconds.get("upload", 0.0) + time.perf_counter() - clock
            return
        with self._active:
            if self._mask_vbo is None or self._mask_vbo.size < max(data.nbytes, 16):
                if self._mask_vbo is not None:
                    self._mask_vbo.release()
                self._mask_vbo = self.ctx.buffer(reserve=max(data.nbytes, 16))
            if data.nbytes:
                self._mask_vbo.write(data.tobytes())
        self._mask_key = key
        stats.seconds["upload"] = stats.seconds.get("upload", 0.0) + time.perf_counter() - clock

    def _upload_cells(self, masks):
        n = len(self._sorted)
        rows = max(1, -(-n // CELLS_PER_ROW))
        table = np.zeros((rows * CELLS_PER_ROW, CELL_TEXELS * 4), np.float32)
        table[:n, :_FLOATS_PER_CELL] = self._sorted
        table[:n, _FLOATS_PER_CELL] = masks
        with self._active:
            if self._cell_tex is not None:
                self._cell_tex.release()
            self._cell_tex = self.ctx.texture((CELLS_PER_ROW * CELL_TEXELS, rows), 4, table.tobytes(), dtype="f4")
            self._cell_tex.filter = (0x2600, 0x2600)  # NEAREST (texelFetch ignores it anyway)

    def _vertex_array(self, prog):
        if self.cells == "texture":
            return self.ctx.vertex_array(prog, [])
        # Attributes the linker dropped (unused varyings) become padding.
        used = [name for name in _ATTRS if name in prog]
        fmt = " ".join("4f" if name in prog else "16x" for name in _ATTRS) + " /i"
        content = [(self._vbo, fmt, *used)]
        if "c_mask" in prog:
            content.append((self._mask_vbo, "i /i", "c_mask"))
        return self.ctx.vertex_array(prog, content)

    # ------------------------------------------------------------------ frame
    def render(self, tf: TransferFunction, camera: Camera, *, mode: str = "analytic", n_parts: int = 10,
               stats: GLStats | None = None) -> np.ndarray:
        """Render one frame; same arguments and result as :func:`bivar.core.render.render_cpu`."""
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
        if mode == "1d" and tf.transfer1d is None:
            raise TransferFunctionError("mode 1d needs a 'transfer1d' in the transfer function")
        if mode == "approx" and not 1 <= int(n_parts) <= 64:
            raise GLRenderError(f"approx mode on the GL pass takes 1 to 64 parts per segment, got {n_parts}")
        stats = stats if stats is not None else GLStats()
        self._check_tf_limits(tf, mode)
        clock = time.perf_counter()
        keep = visible_cells(self.mesh, tf, mode) & self.drawable
        stats.cells_total, stats.cells_drawn = self.mesh.n_tets, int(keep.sum())
        stats.seconds["cull"] = time.perf_counter() - clock
        prog, defines = self.program(tf, mode, camera)
        self._order(camera, keep, stats)
        if "WIDGET_MASK" in defines:
            self._masks(tf, stats)
        info = getattr(self, "_order_info", None)
        if info is not None:
            stats.order, stats.order_exact_graph, stats.cells_in_cycles = info.method, info.exact_graph, info.cells_in_cycles

        clock = time.perf_counter()
        width, height = camera.width, camera.height
        fbo = self._framebuffer(width, height)
        with self._active:
            _ = self.ctx.error  # errors of earlier GL users of this context are not ours
            fbo.use()
            fbo.viewport = (0, 0, width, height)
            fbo.clear(0.0, 0.0, 0.0, 0.0)
            if prog is not None and self._n_instances:
                self._set_uniforms(prog, tf, mode, n_parts, camera, defines)
                import moderngl
                self.ctx.disable(moderngl.DEPTH_TEST)
                self.ctx.enable(moderngl.BLEND | moderngl.CULL_FACE)
                self.ctx.front_face = "ccw"
                self.ctx.cull_face = "front"
                self.ctx.blend_func = (moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA)
                self.ctx.blend_equation = moderngl.FUNC_ADD
                if "NEEDS_FB_TABLE" in defines and "fb_table" in prog:
                    self._table().use(location=0)
                    prog["fb_table"].value = 0
                if self.cells == "texture":
                    self._cell_tex.use(location=1)
                    prog["cell_table"].value = 1
                vao = self._vertex_array(prog)
                vao.render(mode=moderngl.TRIANGLES, vertices=12, instances=self._n_instances)
                vao.release()
            self.ctx.finish()
            stats.seconds["draw"] = time.perf_counter() - clock
            clock = time.perf_counter()
            raw = fbo.read(components=4, dtype="f4")
            gl_error = self.ctx.error
        if gl_error != "GL_NO_ERROR":
            raise GLRenderError(f"OpenGL reported {gl_error} during the frame; use --backend cpu and report this")
        image = np.frombuffer(raw, dtype=np.float32).reshape(height, width, 4)[::-1].copy()
        stats.seconds["readback"] = time.perf_counter() - clock
        if self.check_finite and not np.all(np.isfinite(image)):
            bad = int((~np.isfinite(image)).any(axis=2).sum())
            raise GLRenderError(f"the GL pass produced {bad} non-finite pixels (a driver or shader fault); "
                                "use --backend cpu and report this")
        return image

    def _set_uniforms(self, prog, tf, mode, n_parts, camera, defines):
        forward, right, up = camera.basis()

        def put(name, value):
            if name in prog:
                prog[name].value = value

        def put_array(name, rows):
            if name in prog:
                prog[name].write(np.asarray(rows, dtype=np.float32).tobytes())

        eye = camera.position - self.origin
        put("u_eye", tuple(eye))
        put("u_forward", tuple(forward))
        put("u_right", tuple(right))
        put("u_up", tuple(up))
        if camera.is_ortho:
            hw, hh = camera.ortho_height * camera.aspect / 2.0, camera.ortho_height / 2.0
            put("u_proj", (1.0 / hw, 1.0 / hh, hw, hh))
        else:
            t = camera.tan_half_fov()
            put("u_proj", (1.0 / (t * camera.aspect), 1.0 / t, t * camera.aspect, t))
        diag = float(np.linalg.norm(self.mesh.points.max(axis=0) - self.mesh.points.min(axis=0))) or 1.0
        put("u_near", 1e-6 * diag)
        put("u_viewport", (float(camera.width), float(camera.height)))
        put("u_unit", float(tf.unit_distance))
        sh = tf.shading
        put("u_shading", (sh.ambient, sh.diffuse, sh.specular, sh.shininess))
        put("u_silhouette", float(tf.silhouette_power))
        if mode == "approx":
            put("u_n_parts", int(n_parts))
        if mode in ("analytic", "approx"):
            colors, regions, params = widget_uniforms(tf)
            put_array("u_wcolor", colors)
            put_array("u_wregion", regions)
            put_array("u_wparam", params)
        else:
            put_array("u_knot_s", [float(v) for v in tf.transfer1d.s])
            put_array("u_knot_rgba", [tuple(map(float, r)) for r in tf.transfer1d.rgba])

    def release(self):
        """Free the GL objects (the context stays)."""
        with self._active:
            for obj in [self._vbo, self._mask_vbo, self._cell_tex, self._fbo, self._fb_tex,
                        *[p for p in self._programs.values() if p]]:
                if obj is not None:
                    obj.release()
            if self._fbo is not None:
                self._color.release()
        self._vbo = self._mask_vbo = self._cell_tex = self._fbo = self._fb_tex = None
        self._mask_key = None
        self._fbo_size = None
        self._programs = {}
        self._view_key = None


_RENDERERS: dict = {}


def render_gl(mesh, tf: TransferFunction, camera: Camera, *, mode: str = "analytic", n_parts: int = 10,
              stats: GLStats | None = None, order: str = "mpvo") -> np.ndarray:
    """Render with the GL pass; a renderer per mesh is kept for the next call.

    Parameters
    ----------
    mesh : TetMesh
    tf : TransferFunction
    camera : Camera
    mode : {"analytic", "approx", "1d"}
    n_parts : int
        Parts per segment in ``approx`` mode (1..64).
    stats : GLStats, optional
        Filled with cell counts and the time split (cull, sort, upload, draw, readback).
    order : {"mpvo", "levels", "centroid"}

    Returns
    -------
    (height, width, 4) float32, premultiplied linear RGBA, row 0 at the top.

    Raises
    ------
    GLUnavailableError
        No EGL / OpenGL 3.3.
    GLRenderError
        Mesh or transfer function beyond the context's limits.
    """
    key = (id(mesh), order)
    entry = _RENDERERS.get(key)
    if entry is None or entry.mesh is not mesh:
        if len(_RENDERERS) > 4:
            for old in list(_RENDERERS.values()):
                old.release()
            _RENDERERS.clear()
        entry = _RENDERERS[key] = GLRenderer(mesh, order=order)
    return entry.render(tf, camera, mode=mode, n_parts=n_parts, stats=stats)
