"""The projected-tetrahedra pass on moderngl: ``render_gl`` and ``GLRenderer``.

What to draw comes from `bivar.plan.FramePlanner` (culling, order, cell
texture, uniform block, program variant); this module compiles the variant
with the declarations `bivar.plan.interface` generates, uploads what the plan
says changed, draws one instance per cell (a 6-vertex triangle strip from ``gl_VertexID``,
front faces culled, so each pixel whose ray leaves a cell gets exactly one
fragment, also with the camera inside it) with (ONE, ONE_MINUS_SRC_ALPHA)
blending into an RGBA32F target, and reads it back.
"""
from __future__ import annotations

import json
import time

import numpy as np

from ..core import tables
from ..core.camera import Camera
from ..core.limits import check_image_cost
from ..core.transfer import TransferFunction
from ..plan import FramePlanner, FrameStats, PlanError, View, interface
from ..shaderlib import ShaderError, assemble
from .context import Active, GLRenderError, RayPathRefused, shared_context  # noqa: F401 (the backend's errors)
from .raycast import GLRayCaster

PREAMBLE = "#version 330 core"
#: How a frame far from its prediction says to fit the cost model again (`CostModel.observe_frame`).
REFIT = "`bivar doctor --calibrate`"
GLStats = FrameStats   # the name this backend's callers know


def build_sources(defines: dict) -> tuple:
    """(vertex, fragment) `ShaderSource` of a program variant for GLSL 3.3."""
    vert = assemble("pt.vert", preamble=PREAMBLE, defines=defines,
                    declarations=interface.glsl_declarations("vertex", defines))
    frag = assemble("pt.frag", preamble=PREAMBLE, defines=defines,
                    declarations=interface.glsl_declarations("fragment", defines))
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


class GLRenderer:
    """A mesh uploaded once, rendered for any transfer function, mode, camera and transform.

    Parameters
    ----------
    mesh : TetMesh
    order : {"mpvo", "centroid"}
        Visibility order (:mod:`bivar.core.visibility`).
    context : moderngl.Context, optional
        Default: one shared standalone EGL context per process.
    cells : CellTable, optional
        `mesh`'s, prepared already (a time series' step, `bivar.core.series.TimeSeries.prepared`).
    """

    def __init__(self, mesh, *, order: str = "mpvo", context=None, cells=None):
        self.ctx = context if context is not None else shared_context()
        self._active = Active(self.ctx)
        self.planner = FramePlanner(mesh, order=order, cells=cells)
        self.mesh = mesh
        self._programs = {}
        self._fbo = self._color = self._fbo_size = None
        self._fb_tex = self._cell_tex = self._ubo = None
        self._vao = {}
        self.check_finite = True
        #: `bivar.plan.cost.CostModel` that predicts each frame (stats.predicted_ms) and makes auto's
        #: choice; None: `bivar.gl.calibrate.shared_model`'s on the first auto frame: the one kept on
        #: this machine, else fitted then (a few seconds) if `fit_cost_model`, else auto's cells-per-pixel rule.
        self.cost_model = None
        self.fit_cost_model = True
        #: Scale later predictions by the frames measured (`CostModel.observe`); off, auto's choice is a
        #: function of the frame alone, so every process (a Dask worker's frames) chooses alike.
        self.learn_from_frames = True
        self._check_limits()
        self.rays = GLRayCaster(self)

    @property
    def setup_seconds(self) -> float:
        return self.planner.setup_seconds

    @property
    def order_method(self) -> str:
        return self.planner.order_method

    @order_method.setter
    def order_method(self, method: str):
        self.planner.set_order(method)

    def _limit(self, name: str, default: int) -> int:
        with self._active:
            return int(self.ctx.info.get(name) or default)

    def _check_limits(self):
        n = int(self.planner.cells.drawable.sum())
        max_size = self._limit("GL_MAX_TEXTURE_SIZE", 16384)
        rows = -(-n // interface.CELLS_PER_ROW)
        if interface.CELLS_PER_ROW * interface.CELL_TEXELS > max_size or rows > max_size:
            raise GLRenderError(
                f"mesh too large for the GL pass: {n:,} cells need a {interface.CELLS_PER_ROW * interface.CELL_TEXELS}"
                f" x {rows} float texture, over this context's GL_MAX_TEXTURE_SIZE {max_size} (at most "
                f"{interface.CELLS_PER_ROW * max_size:,} cells); render a decimated mesh, or use --backend cpu")

    def _check_tf_limits(self, tf, mode):
        max_block = self._limit("GL_MAX_UNIFORM_BLOCK_SIZE", 16384)
        need = 16 * (22 + (3 * len(tf.widgets) if mode != "1d" else 2 * len(tf.transfer1d.s)))
        if need > max_block:
            raise GLRenderError(f"transfer function too large for this GL context: needs a {need}-byte uniform "
                                f"block, the limit is {max_block}; use fewer widgets / knots, or --backend cpu")

    # ------------------------------------------------------------------ GL objects
    def program(self, defines):
        key = json.dumps(defines, sort_keys=True)
        if key not in self._programs:
            vert, frag = build_sources(defines)
            with self._active:
                self._programs[key] = _compile(self.ctx, vert, frag)
        return self._programs[key]

    def _table(self):
        if self._fb_tex is None:
            table = tables.load_table(tables.RAMP)
            n = table.shape[0]
            if n > self._limit("GL_MAX_TEXTURE_SIZE", 16384):
                raise GLRenderError(f"F/B table of {n} texels exceeds this context's GL_MAX_TEXTURE_SIZE")
            with self._active:
                tex = self.ctx.texture((n, n), 2, table.tobytes(), dtype="f4")
                tex.filter = (0x2601, 0x2601)  # LINEAR (ramp.glsl: one bilinear fetch)
                tex.repeat_x = tex.repeat_y = False
                self._fb_tex = tex
        return self._fb_tex

    def _framebuffer(self, width, height):
        if self._fbo_size != (width, height):
            max_size = self._limit("GL_MAX_RENDERBUFFER_SIZE", 16384)
            if max(width, height) > max_size:
                raise GLRenderError(f"image {width}x{height} exceeds this context's largest target ({max_size})")
            with self._active:
                # New before old: moderngl re-binds the previous framebuffer after
                # making one, which must still exist (else GL_INVALID_OPERATION).
                old = (self._fbo, self._color)
                self._color = self.ctx.texture((width, height), 4, dtype="f4")
                self._fbo = self.ctx.framebuffer(color_attachments=[self._color])
                self._fbo.use()
                _ = self.ctx.error   # a re-bind of a framebuffer another renderer released
                for obj in old:
                    if obj is not None:
                        obj.release()
                self._fbo_size = (width, height)
        return self._fbo

    def _upload_uniforms(self, uniforms):
        data = uniforms.tobytes()
        with self._active:
            if self._ubo is None or self._ubo.size != len(data):
                if self._ubo is not None:
                    self._ubo.release()
                self._ubo = self.ctx.buffer(reserve=len(data))
            self._ubo.write(data)
        return self._ubo

    def _upload(self, plan, stats):
        clock = time.perf_counter()
        with self._active:
            if plan.cell_texture is not None:
                rows, floats = plan.cell_texture.shape
                if self._cell_tex is None or self._cell_tex.size != (floats // 4, rows):
                    if self._cell_tex is not None:
                        self._cell_tex.release()
                    self._cell_tex = self.ctx.texture((floats // 4, rows), 4, dtype="f4")
                    self._cell_tex.filter = (0x2600, 0x2600)  # NEAREST (texelFetch ignores it anyway)
                self._cell_tex.write(plan.cell_texture.tobytes())
        self._upload_uniforms(plan.uniforms)
        stats.seconds["upload"] = time.perf_counter() - clock

    # ------------------------------------------------------------------ frame
    def render(self, tf: TransferFunction, camera: Camera | View, *, mode: str = "analytic", n_parts: int = 10,
               model=None, preview: bool = False, stats: FrameStats | None = None, method: str = "pt",
               brick=None,
               approx_error: float | None = None) -> np.ndarray:
        """Render one frame; same arguments and result as :func:`bivar.core.render.render_cpu`.

        `camera` may also be a `bivar.plan.View` (a region of an image is
        drawn at the region's size); `model` places the mesh (4x4, default identity);
        `preview` lets the planner keep the last order for a slightly turned view.
        `method`: "pt" (projected tetrahedra), "rays" (the ray caster, OpenGL 4.3) or "auto"
        (the planner's cost model, `bivar.plan.rays.choose_method`); ``stats.method`` and
        ``stats.method_reason`` say which ran and why. `approx_error` (approx mode): each segment
        takes the parts that keep every pixel within it (`bivar.core.integrate.approx_parts`).
        `brick` (a `bivar.core.bricks.Brick`, ray path only): the segments whose midpoint its box holds.
        """
        stats = stats if stats is not None else FrameStats()
        if brick is not None and method != "rays":
            raise PlanError("a brick is drawn on the ray path only (method='rays'): projected tetrahedra would "
                            "need each cell clipped at the brick's faces")
        view = camera if isinstance(camera, View) else View.from_camera(camera)
        if mode in ("analytic", "approx", "1d") and (mode != "1d" or tf.transfer1d is not None):
            self._check_tf_limits(tf, mode)
        check_image_cost(*view.rect[2:], "gl")
        available = self.rays.available
        if method == "auto" and self.cost_model is None:
            from .calibrate import shared_model
            self.cost_model = shared_model(type(self), self.ctx, fit=self.fit_cost_model)
        variant = self.planner.variant(tf, n_parts, approx_error)
        stats.method, stats.method_reason = self.planner.choose(
            tf, view, method=method, mode=mode, model=model, rays_available=available, cost_model=self.cost_model,
            stats=stats, n_parts=n_parts, approx_error=approx_error, variant=variant)
        if method == "auto" and self.cost_model is None and available:
            stats.method_reason += " (no cost model is kept on this machine yet: `bivar doctor --calibrate` fits one)"
        if stats.method == "rays":
            if not available:
                raise GLRenderError("the ray path needs OpenGL 4.3 (compute shaders), which this context lacks; "
                                    "use --method pt")
            try:
                image = self._render_rays(tf, view, mode, n_parts, model, stats, brick, approx_error=approx_error)
                self._observe(stats, mode, variant)
                return image
            except RayPathRefused as refusal:
                if method != "auto":
                    raise
                stats.method, stats.method_reason = "pt", f"{stats.method_reason}; then refused by the ray path: {refusal}"
                stats.predicted_ms = stats.predicted.get("pt", 0.0)
        plan = self.planner.plan(tf, view, mode=mode, n_parts=n_parts, model=model, preview=preview, stats=stats,
                                 approx_error=approx_error)
        _, _, width, height = plan.rect
        fbo = self._framebuffer(width, height)
        if not plan.empty:
            prog = self.program(plan.defines)
            if plan.needs_fb_table:
                self._table()
            self._upload(plan, stats)
        clock = time.perf_counter()
        with self._active:
            _ = self.ctx.error  # errors of earlier GL users of this context are not ours
            fbo.use()
            fbo.viewport = (0, 0, width, height)
            fbo.clear(0.0, 0.0, 0.0, 0.0)
            if not plan.empty:
                import moderngl
                self.ctx.disable(moderngl.DEPTH_TEST)
                self.ctx.enable(moderngl.BLEND | moderngl.CULL_FACE)
                self.ctx.front_face = "ccw"
                self.ctx.cull_face = "front"
                self.ctx.blend_func = (moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA)
                self.ctx.blend_equation = moderngl.FUNC_ADD
                for name, binding in interface.samplers(plan.defines):
                    if name in prog:
                        prog[name].value = binding
                self._cell_tex.use(location=interface.SAMPLER_BINDING["cell_table"])
                if plan.needs_fb_table:
                    self._fb_tex.use(location=interface.SAMPLER_BINDING["fb_table"])
                if interface.GLSL_BLOCK in prog:
                    prog[interface.GLSL_BLOCK].binding = 0
                self._ubo.bind_to_uniform_block(0)
                vao = self.ctx.vertex_array(prog, [])
                vao.render(mode=moderngl.TRIANGLE_STRIP, vertices=interface.VERTICES_PER_CELL,
                           instances=plan.n_instances)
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
            # The input's ranges passed the planner's check_ranges, so this one is the GL pass's own.
            bad = int((~np.isfinite(image)).any(axis=2).sum())
            raise GLRenderError(f"the GL pass produced {bad} non-finite pixels although the input's values fit "
                                "float32 (a driver or shader fault); use --backend cpu and report this")
        self._observe(stats, mode, variant)
        return image

    def predict(self, tf: TransferFunction, camera: Camera | View, *, method: str = "pt", mode: str = "analytic",
                n_parts: int = 10, approx_error: float | None = None, model=None) -> float:
        """The cost model's ms for a frame on `method` ("pt" or "rays"), before it is drawn (0: no model)."""
        view = camera if isinstance(camera, View) else View.from_camera(camera)
        stats = FrameStats()
        self.planner.choose(tf, view, method=method, mode=mode, model=model, rays_available=self.rays.available,
                            cost_model=self.cost_model, stats=stats, n_parts=n_parts, approx_error=approx_error,
                            variant=self.planner.variant(tf, n_parts, approx_error))
        return stats.predicted.get(method, 0.0)

    def _observe(self, stats, mode, variant):
        if self.cost_model is not None:
            self.cost_model.observe_frame(stats, mode, variant, refit=REFIT, learn=self.learn_from_frames)

    def _render_rays(self, tf, view, mode, n_parts, model, stats, brick=None, approx_error=None):
        plan = self.planner.plan_rays(tf, view, mode=mode, n_parts=n_parts, model=model, stats=stats, brick=brick,
                                      approx_error=approx_error)
        ubo = fb_table = None
        if not plan.empty:
            ubo = self._upload_uniforms(plan.uniforms)
            fb_table = self._table() if plan.needs_fb_table else None
        image = self.rays.render(plan, fb_table, ubo)
        if self.check_finite and not np.all(np.isfinite(image)):
            bad = int((~np.isfinite(image)).any(axis=2).sum())
            raise GLRenderError(f"the ray path produced {bad} non-finite pixels although the input's values fit "
                                "float32 (a driver or shader fault); use --method pt and report this")
        return image

    def release(self):
        """Free the GL objects (the context stays)."""
        self.rays.release()
        with self._active:
            for obj in [self._cell_tex, self._fbo, self._color, self._fb_tex, self._ubo, *self._programs.values()]:
                if obj is not None:
                    obj.release()
        self._cell_tex = self._fbo = self._color = self._fb_tex = self._ubo = self._fbo_size = None
        self._programs = {}
        self.planner.invalidate()


_RENDERERS: dict = {}


def render_gl(mesh, tf: TransferFunction, camera: Camera, *, mode: str = "analytic", n_parts: int = 10,
              stats: FrameStats | None = None, order: str = "mpvo", method: str = "pt",
              approx_error: float | None = None) -> np.ndarray:
    """Render with the GL pass; a renderer per mesh is kept for the next call.

    Parameters
    ----------
    mesh : TetMesh
    tf : TransferFunction
    camera : Camera
    mode : {"analytic", "approx", "1d"}
    n_parts : int
        Parts per segment in ``approx`` mode (1..1024).
    approx_error : float, optional
        ``approx`` mode: the error bound each segment picks its parts for, instead of `n_parts`.
    stats : FrameStats, optional
        Filled with cell counts and the time split (cull, sort, pack, upload, draw, readback).
    order : {"mpvo", "centroid"}
    method : {"pt", "rays", "auto"}
        Projected tetrahedra, the ray caster, or the planner's choice (`GLRenderer.render`).

    Returns
    -------
    (height, width, 4) float32, premultiplied linear RGBA, row 0 at the top.

    Raises
    ------
    GLUnavailableError
        No EGL / OpenGL 3.3.
    GLRenderError, bivar.plan.PlanError
        Input beyond the context's or the pass's limits (the message says which).
    """
    key = (id(mesh), order)
    entry = _RENDERERS.get(key)
    if entry is None or entry.mesh is not mesh:
        if len(_RENDERERS) > 4:
            for old in list(_RENDERERS.values()):
                old.release()
            _RENDERERS.clear()
        entry = _RENDERERS[key] = GLRenderer(mesh, order=order)
    return entry.render(tf, camera, mode=mode, n_parts=n_parts, stats=stats, method=method, approx_error=approx_error)
