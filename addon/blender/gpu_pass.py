"""The projected-tetrahedra pass on Blender's ``gpu`` module (the viewport's and the engine's).

What to draw comes from `bivar.plan.FramePlanner`, exactly as for the
moderngl backend; this module turns the declarations of
`bivar.plan.interface` into a ``GPUShaderCreateInfo`` (the uniform block as a
``typedef_source`` + ``uniform_buf``, the samplers, the flat varyings, the
short uniform names as ``define``\\ s), uploads what the plan says changed,
and draws one instance per cell (a 6-vertex triangle strip, back faces only) with
premultiplied blending (ONE, ONE_MINUS_SRC_ALPHA). `GPUPass.render` reads an
RGBA32F offscreen back: the image of `bivar.core.render.render_cpu` for the
same camera, within float32.

The object's world matrix is a uniform (``model``): moving, rotating or
scaling a volume re-sorts for the new eye position but rebuilds no cell data.
"""
from __future__ import annotations

import time

import bpy
import gpu
import numpy as np

from ..core import tables
from ..core.errors import BivarError
from ..plan import FramePlanner, FrameStats, View, calibrate, interface
from ..shaderlib import ShaderError, assemble
from .gpu_rays import (GPURayCaster, RayPathRefused, compute_available, float_buffer, padded_texture,
                       program_key)

_GPU_TYPES = {"vec4": "VEC4", "vec3": "VEC3", "int": "INT"}


class GPUUnavailableError(BivarError):
    """Blender's gpu module cannot draw here (no GPU context)."""


#: Pixels of the frame that `GPUPass.upload_step` draws after compiling a frame's programs.
WARM_UP_PIXELS = 24 * 14
#: How auto's reason says to fit the cost model here (`bivar.blender.calibration`).
REFIT = "the bivar Volume panel's Time This GPU (bpy.ops.bivar.calibrate())"
_COST_MODELS: dict = {}   # `fitted_on()` -> the CostModel kept for it, once read


def fitted_on() -> tuple:
    """What this process's cost model is fitted on and kept under (`bivar.plan.calibrate.model_path`):
    the Blender and the GPU its gpu module draws with."""
    return ("blender", bpy.app.version_string, gpu.platform.vendor_get(), gpu.platform.renderer_get(),
            gpu.platform.version_get())


def kept_cost_model():
    """The cost model kept for this Blender and GPU (`bivar.blender.calibration` fits it), or None."""
    key = fitted_on()
    if key not in _COST_MODELS:
        model = calibrate.kept_model(key)
        if model is None:
            return None   # looked for again at the next auto frame: a calibration may keep one meanwhile
        _COST_MODELS[key] = model
    return _COST_MODELS[key]


def use_cost_model(model) -> None:
    """Make `model` this process's cost model for the GPU it was fitted on (a calibration just now)."""
    _COST_MODELS[fitted_on()] = model


def can_draw() -> bool:
    """Whether the gpu module can make GPU objects in this process and run the ray path's compute programs
    (background mode has no GPU context until a render: `gpu_unavailable_message`)."""
    try:
        gpu.types.Buffer("FLOAT", 1)
    except SystemError:
        return False
    return compute_available()


def gpu_unavailable_message(error) -> str:
    return (f"bivar cannot draw: Blender's gpu module has no GPU context here ({error}). "
            "Renders need a GPU context (any OpenGL 4.3 GPU or Mesa llvmpipe; in background mode "
            "Blender makes one only for render engines with bl_use_gpu_context).")


# ---------------------------------------------------------------------------
# Shaders

def create_shader(defines: dict):
    """The pass for one program variant, declared from `bivar.plan.interface`."""
    vert = assemble("pt.vert", defines=defines)
    frag = assemble("pt.frag", defines=defines)
    info = gpu.types.GPUShaderCreateInfo()
    info.typedef_source(interface.struct_source(defines))
    info.uniform_buf(0, interface.BLOCK_TYPE, interface.BLOCK_NAME)
    for name, expr in interface.name_defines().items():
        info.define(name, expr)
    for name, binding in interface.samplers(defines):
        info.sampler(binding, "FLOAT_2D", name)
    iface = gpu.types.GPUStageInterfaceInfo("bivar_pt_iface")
    for name, kind in interface.varyings(defines):
        iface.flat(_GPU_TYPES[kind], name)
    info.vertex_out(iface)
    for slot, (name, kind) in enumerate(interface.outputs(defines)):
        info.fragment_out(slot, kind.upper(), name)
    info.vertex_source(vert.text)
    info.fragment_source(frag.text)
    try:
        return gpu.shader.create_from_info(info)
    except Exception as error:
        raise ShaderError("GLSL compile/link failed in Blender's gpu module:\n"
                          + vert.explain(str(error)) + "\n" + frag.explain(str(error))) from None


# ---------------------------------------------------------------------------

class GPUPass:
    """One mesh (in its object's own frame) ready to draw with any transfer function, view and transform.

    Parameters
    ----------
    mesh : TetMesh
    order : {"mpvo", "centroid"}
    cells : CellTable, optional, `mesh`'s, prepared already (off the main thread)
    """

    def __init__(self, mesh, order: str = "mpvo", cells=None):
        self.mesh = mesh
        self.planner = FramePlanner(mesh, order=order, cells=cells)
        n = int(self.planner.cells.drawable.sum())
        rows = -(-n // interface.CELLS_PER_ROW)
        limit = gpu.capabilities.max_texture_size_get()
        width = interface.CELLS_PER_ROW * interface.CELL_TEXELS
        if width > limit or rows > limit:
            raise BivarError(f"mesh too large for this GPU: {n:,} cells need a {width} x {rows} float texture, "
                             f"over its texture size limit {limit}")
        self._shaders = {}
        self._cell_tex = None
        self._depth = None   # (scene depth array, its texture): `_depth_texture`
        self._batch = None
        self.rays = GPURayCaster(self.planner)
        # (ray tables, the projections (`View.is_ortho`) whose first frame's programs `upload_step` compiled)
        self._compiled = (None, frozenset())
        #: `bivar.plan.cost.CostModel` that predicts this pass's frames; None: for auto frames, the one kept
        #: for this GPU (`kept_cost_model`), else auto's cells-per-pixel rule.
        self.cost_model = None
        #: Scale later predictions by the frames measured (`CostModel.observe`).
        self.learn_from_frames = True

    def release(self):
        """Let go of this pass's GPU objects (its textures and programs); a later frame makes them again."""
        self._shaders, self._cell_tex, self._depth, self._batch = {}, None, None, None
        self.rays = GPURayCaster(self.planner)
        self._compiled = (None, frozenset())

    def use_step(self, mesh, cells=None):
        """Draw `mesh` from now on: a time series' next step, with this pass's points and cells
        (`bivar.io.series.same_geometry`). Its table is `cells` or this one's `CellTable.with_fields`;
        the programs, the ray path's geometry textures and the visibility order stay
        (`FramePlanner.for_step`), the fields go up with the next frame."""
        self.mesh = mesh
        cells = cells if cells is not None else self.planner.cells.with_fields(mesh)
        self.planner = self.planner.for_step(mesh, cells)
        self.rays.planner = self.planner

    def shader(self, defines):
        key = program_key(defines)
        if key not in self._shaders:
            self._shaders[key] = create_shader(defines)
        return self._shaders[key]

    def batch(self):
        if self._batch is None:
            fmt = gpu.types.GPUVertFormat()
            self._batch = gpu.types.GPUBatch(type="TRI_STRIP",
                                             buf=gpu.types.GPUVertBuf(fmt, interface.VERTICES_PER_CELL))
        return self._batch

    # ------------------------------------------------------------------ choosing the path
    def choose(self, tf, view: View, *, method: str, mode: str, model, stats: FrameStats, n_parts: int = 10,
               depth_output: bool = False) -> str:
        """Which path draws this frame ("pt" or "rays"), recorded with why in `stats` (as `bivar.gl.renderer`),
        with the cost model's predictions where there is one."""
        available = compute_available()
        cost_model = self._cost_model(method)
        stats.method, stats.method_reason = self.planner.choose(
            tf, view, method=method, mode=mode, model=model, rays_available=available, cost_model=cost_model,
            stats=stats, n_parts=n_parts, variant=self.planner.variant(tf, n_parts))
        if method == "auto" and cost_model is None and available:
            stats.method_reason += f" (no cost model is kept for this GPU yet: {REFIT} fits one)"
        if stats.method == "rays" and not available:
            raise BivarError("the ray path needs compute shaders, which this GPU context lacks; use method pt")
        if stats.method == "rays" and depth_output:
            # The walk writes colour only; the Depth pass's alpha-weighted depth comes from PT (exact too).
            stats.method, stats.method_reason = "pt", f"{stats.method_reason}; the Depth pass is drawn by PT"
            stats.predicted_ms = stats.predicted.get("pt", 0.0)
        return stats.method

    def _cost_model(self, method: str):
        if self.cost_model is not None:
            return self.cost_model
        return kept_cost_model() if method == "auto" else None

    def predict(self, tf, view: View, *, method: str, mode: str = "analytic", n_parts: int = 10,
                model=None) -> float:
        """The cost model's ms for a frame on `method` ("pt" or "rays") before it is drawn (0: no model)."""
        stats = FrameStats()
        self.planner.choose(tf, view, method=method, mode=mode, model=model, rays_available=compute_available(),
                            cost_model=self._cost_model("auto"), stats=stats, n_parts=n_parts,
                            variant=self.planner.variant(tf, n_parts))
        return stats.predicted.get(method, 0.0)

    def _observe(self, tf, stats, mode, n_parts, method):
        """After a frame `render` read back (its time is whole: the read waits for the GPU)."""
        cost_model = self._cost_model(method)
        if cost_model is not None:
            cost_model.observe_frame(stats, mode, self.planner.variant(tf, n_parts), refit=REFIT,
                                     learn=self.learn_from_frames)

    def upload_step(self, tf, view: View, *, method: str, mode: str, model, n_parts: int = 10,
                    row_report: bool = False) -> bool:
        """Do the next part of what the ray path's first frame of this view needs before it draws: upload the
        tables (`GPURayCaster.upload_step`), then compile the frame's programs, upload its culling mask
        (`GPURayCaster.compile_step`) and draw a frame of `WARM_UP_PIXELS` with them (llvmpipe compiles a
        program's code at its first dispatch or draw: 45-60 ms of the Blunt Fin's first preview). False when
        nothing is left (or the frame will tell why it cannot draw)."""
        tables, projections = self._compiled
        if tables is not self.planner._rays:
            projections = frozenset()
        if self.rays.uploaded() and view.is_ortho in projections:
            return False   # every redraw after the first: no second choice beside the frame's own
        try:
            stats = FrameStats()
            if self.choose(tf, view, method=method, mode=mode, model=model, stats=stats, n_parts=n_parts) != "rays":
                return False
            if self.rays.upload_step(self.planner.rays):
                return True
            return self._warm_up(tf, view, mode, n_parts, model, method, row_report)
        except (BivarError, MemoryError, ValueError):
            return False   # the frame itself fails and reports it by name

    def prepare_first_frame(self, tf, view: View, *, method: str, mode: str, model, n_parts: int = 10,
                            row_report: bool = False) -> None:
        """All that `upload_step` does, at once (an import: `bivar.blender.viewport.prepare_first_draw`), and
        the programs for `tf` even where this pass compiled the view's first frame for another one."""
        try:
            stats = FrameStats()
            if self.choose(tf, view, method=method, mode=mode, model=model, stats=stats, n_parts=n_parts) == "rays":
                self.rays.prepare(self.planner.rays)
                self._warm_up(tf, view, mode, n_parts, model, method, row_report)
        except (BivarError, MemoryError, ValueError):
            pass   # the frame itself fails and reports it by name

    def _warm_up(self, tf, view, mode, n_parts, model, method, row_report) -> bool:
        """Compile the view's ray frame's programs and upload its culling mask, then draw a frame of
        `WARM_UP_PIXELS` with them; whether they were compiled now (False: there already). The tables are
        up; `upload_step` asks for nothing more for this projection."""
        tables, projections = self._compiled
        self._compiled = (self.planner._rays, (projections if tables is self.planner._rays else frozenset())
                          | {view.is_ortho})
        plan = self._ray_plan(tf, view, mode, n_parts, model, FrameStats(), row_report)
        if plan.empty or not self.rays.compile_step(plan):
            return False
        small = view.scaled(int(np.ceil(np.sqrt(view.rect[2] * view.rect[3] / WARM_UP_PIXELS))))
        self._ray_frame(tf, small, mode, n_parts, model, FrameStats(), method, row_report)
        return True

    def _ray_plan(self, tf, view, mode, n_parts, model, stats, row_report):
        plan = self.planner.plan_rays(tf, view, mode=mode, n_parts=n_parts, model=model, stats=stats)
        if row_report:
            plan.defines = dict(plan.defines, ROW_REPORT=True)
        return plan

    def _ray_frame(self, tf, view, mode, n_parts, model, stats, method, row_report=False):
        """The ray path's frame: (image texture, its framebuffer), None when nothing is drawn, or False
        when the ray path refused the view and auto draws it with PT (``stats`` says so).

        With `row_report` the walk counts each row's visits and segments (``stats.row_steps``), in a
        program variant of its own (the viewport asks on every pass, previews and tiles, so that it
        compiles one).
        """
        self.rays.prepare(self.planner.rays)
        plan = self._ray_plan(tf, view, mode, n_parts, model, stats, row_report)
        if plan.empty:
            return None
        depth_texture = self._depth_texture(view.scene_depth) if "SCENE_DEPTH_CLIP" in plan.defines else None
        try:
            return self.rays.render(plan, fb_table=fb_texture() if plan.needs_fb_table else None,
                                    scene_depth=depth_texture)
        except RayPathRefused as refusal:
            if method != "auto":
                raise
            stats.method, stats.predicted_ms = "pt", stats.predicted.get("pt", 0.0)
            stats.method_reason = f"{stats.method_reason}; then refused by the ray path: {refusal}"
            return False

    # ------------------------------------------------------------------ drawing
    def draw(self, tf, view: View, *, mode: str = "analytic", n_parts: int = 10, model=None, preview=False,
             stats: FrameStats | None = None, depth_output: bool = False, clip_depths=None, method: str = "pt",
             decided: bool = False) -> FrameStats:
        """Draw into the bound framebuffer (blend, cull and depth state set here, restored after).

        The framebuffer is the view's region (`View.rect`), or the whole image;
        `method`: "pt", "rays" or "auto" (`bivar.plan.rays.choose_method`): the ray path's
        image is composited over the framebuffer with premultiplied blending; `decided`: the
        caller (`render`) chose PT already and ``stats`` says why.
        With `depth_output` it has a second colour target for ``frag_depth``;
        with `clip_depths` (`transmittance`) four targets of transmittances.
        """
        stats = stats if stats is not None else FrameStats()
        if not decided and self.choose(tf, view, method=method, mode=mode, model=model, stats=stats, n_parts=n_parts,
                                       depth_output=depth_output or clip_depths is not None) == "rays":
            frame = self._ray_frame(tf, view, mode, n_parts, model, stats, method)
            if frame is not False:
                if frame is not None:   # the ray path's own framebuffers are unbound again: the caller's is bound
                    gpu.state.viewport_set(0, 0, *view.rect[2:])
                    composite_texture(frame[0])
                return stats
        plan = self.planner.plan(tf, view, mode=mode, n_parts=n_parts, model=model, preview=preview, stats=stats)
        if plan.empty:
            return stats
        defines = plan.defines
        if depth_output:
            defines = dict(defines, DEPTH_OUTPUT=True)
        if clip_depths is not None:
            defines = dict(defines, THRESHOLD_DEPTH=True)
        shader = self.shader(defines)
        clock = time.perf_counter()
        if plan.cell_texture is not None:
            rows, floats = plan.cell_texture.shape
            self._cell_tex = gpu.types.GPUTexture((floats // 4, rows), format="RGBA32F",
                                                  data=float_buffer(plan.cell_texture))
        # Textures are made before the uniform buffer and the shader are bound:
        # creating one after binding the shader left nothing drawn.
        depth_texture = self._depth_texture(view.scene_depth) if "SCENE_DEPTH_CLIP" in plan.defines else None
        fb_table = fb_texture() if plan.needs_fb_table else None
        clip_texture = None
        if clip_depths is not None:   # (h, w, 16) -> 4 RGBA texels per pixel, rows from the bottom
            rows, cols = clip_depths.shape[:2]
            clip_texture = gpu.types.GPUTexture((4 * cols, rows), format="RGBA32F",
                                                data=float_buffer(clip_depths[::-1]))
        ubo = gpu.types.GPUUniformBuf(float_buffer(plan.uniforms))
        stats.seconds["upload"] = time.perf_counter() - clock
        clock = time.perf_counter()
        shader.bind()
        shader.uniform_block(interface.BLOCK_NAME, ubo)
        shader.uniform_sampler("cell_table", self._cell_tex)
        if fb_table is not None:
            shader.uniform_sampler("fb_table", fb_table)
        if depth_texture is not None:
            shader.uniform_sampler("scene_depth", depth_texture)
        if clip_texture is not None:
            shader.uniform_sampler("clip_depths", clip_texture)
        # Transmittances multiply (dst x src, order-free); colours blend back to front.
        gpu.state.blend_set("MULTIPLY" if clip_texture is not None else "ALPHA_PREMULT")
        gpu.state.face_culling_set("FRONT")
        gpu.state.front_facing_set(False)
        gpu.state.depth_mask_set(False)
        gpu.state.depth_test_set("NONE")   # the scene's depth, if any, clips in the fragment stage
        try:
            self.batch().draw_instanced(shader, instance_start=0, instance_count=plan.n_instances)
        finally:
            gpu.state.face_culling_set("NONE")
            gpu.state.blend_set("NONE")
            gpu.state.depth_test_set("NONE")
        stats.seconds["draw"] = time.perf_counter() - clock
        return stats

    def _depth_texture(self, depth: np.ndarray):
        """The scene's depth as a texture, made once per depth array: a view's tiles and previews share the
        viewport's (uploading 1920x1080 of it took 10-20 ms of every refinement tile)."""
        if self._depth is not None and self._depth[0] is depth:
            return self._depth[1]
        texture = padded_texture(depth, "R32F")   # read by pixel: the spare texels never
        self._depth = (depth, texture)   # the array held: its identity is the key
        return texture

    def render(self, tf, view: View, *, mode: str = "analytic", n_parts: int = 10, model=None, preview=False,
               stats: FrameStats | None = None, depth_output: bool = False, method: str = "pt",
               row_report: bool = False):
        """Render offscreen; (h, w, 4) float32 premultiplied RGBA of the view's region, row 0 at the top.

        With `depth_output`, (image, depth) where depth is (h, w, 4) with
        the alpha-weighted view depth in red and the alpha in alpha, composited
        like the colour (`mean_depth` turns it into a depth); PT draws those.
        `method`: "pt", "rays" or "auto"; ``stats.method`` and ``stats.method_reason``
        say which ran and why (auto falls back to PT where the ray path refuses a view); with
        `row_report` the ray path also counts each row's cell visits and segments (``stats.row_steps``).
        With a cost model (auto, `kept_cost_model`) ``stats.predicted_ms`` is its prediction, and the frame
        measured teaches it (`CostModel.observe_frame`).
        """
        stats = stats if stats is not None else FrameStats()
        out = self._read_frame(tf, view, mode, n_parts, model, preview, stats, depth_output, method, row_report)
        self._observe(tf, stats, mode, n_parts, method)
        return out

    def _read_frame(self, tf, view, mode, n_parts, model, preview, stats, depth_output, method, row_report):
        _, _, width, height = view.rect
        if self.choose(tf, view, method=method, mode=mode, model=model, stats=stats, n_parts=n_parts,
                       depth_output=depth_output) == "rays":
            frame = self._ray_frame(tf, view, mode, n_parts, model, stats, method, row_report=row_report)
            if frame is None:
                return np.zeros((height, width, 4), np.float32)
            if frame is not False:
                clock = time.perf_counter()
                with frame[1].bind():
                    image = read_pixels(frame[1], width, height)
                stats.seconds["readback"] = time.perf_counter() - clock
                return image
        if depth_output:
            targets = [make_texture(width, height) for _ in range(2)]
            fb = gpu.types.GPUFrameBuffer(color_slots=targets)
            with fb.bind():
                fb.clear(color=(0.0, 0.0, 0.0, 0.0))
                with gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
                    self.draw(tf, view, mode=mode, n_parts=n_parts, model=model, preview=preview, stats=stats,
                              depth_output=True, decided=True)
                clock = time.perf_counter()
                images = [read_pixels(fb, width, height, slot) for slot in range(2)]
                stats.seconds["readback"] = time.perf_counter() - clock
            return tuple(images)
        offscreen = make_offscreen(width, height)
        try:
            with offscreen.bind():
                fb = gpu.state.active_framebuffer_get()
                fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
                with gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
                    self.draw(tf, view, mode=mode, n_parts=n_parts, model=model, preview=preview, stats=stats,
                              decided=True)
                clock = time.perf_counter()
                image = read_pixels(fb, width, height)
                stats.seconds["readback"] = time.perf_counter() - clock
        finally:
            offscreen.free()
        return image

    def transmittance(self, tf, view: View, clip_depths: np.ndarray, *, mode: str = "analytic", n_parts: int = 10,
                      model=None, stats: FrameStats | None = None) -> np.ndarray:
        """The transmittance from the eye to 16 view depths per pixel: (h, w, 16) float32, row 0 at the top.

        `clip_depths` (h, w, 16) are view depths of the view's region (row 0 at
        the top). Each is this mesh's exact prod (1 - alpha_k) over the ray's
        segments in front of it, the segment it falls in cut there
        (``THRESHOLD_DEPTH`` in pt_fragment.glsl): the accumulation
        `bivar.core.render.threshold_depth` searches on the CPU. Used by the
        renders' Volume Depth pass (`bivar.blender.engine.volume_depth`).
        """
        stats = stats if stats is not None else FrameStats()
        _, _, width, height = view.rect
        targets = [make_texture(width, height) for _ in range(4)]
        fb = gpu.types.GPUFrameBuffer(color_slots=targets)
        with fb.bind():
            fb.clear(color=(1.0, 1.0, 1.0, 1.0))
            with gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
                self.draw(tf, view, mode=mode, n_parts=n_parts, model=model, stats=stats,
                          clip_depths=np.ascontiguousarray(clip_depths, np.float32))
            out = np.concatenate([read_pixels(fb, width, height, slot) for slot in range(4)], axis=-1)
        gpu.shader.unbind()   # a stale program must not outlive this draw (blender-notes: "stale program")
        return out


def read_pixels(fb, width: int, height: int, slot: int = 0) -> np.ndarray:
    buf = gpu.types.Buffer("FLOAT", width * height * 4)
    fb.read_color(0, 0, width, height, 4, slot, "FLOAT", data=buf)
    return np.asarray(buf).reshape(height, width, 4)[::-1].copy()


#: Alpha below which a pixel has no volume depth (Blender's background depth there).
DEPTH_ALPHA_MIN = 1.0 / 255.0
BACKGROUND_DEPTH = 1e10


def mean_depth(depth: np.ndarray) -> np.ndarray:
    """The volume's alpha-weighted mean view depth per pixel from a composited ``frag_depth`` image."""
    alpha = depth[..., 3]
    out = np.full(alpha.shape, BACKGROUND_DEPTH, np.float32)
    seen = alpha >= DEPTH_ALPHA_MIN
    out[seen] = depth[..., 0][seen] / alpha[seen]
    return out


def make_texture(width: int, height: int):
    try:
        return gpu.types.GPUTexture((int(width), int(height)), format="RGBA32F")
    except SystemError as error:
        raise GPUUnavailableError(gpu_unavailable_message(error)) from None


def make_offscreen(width: int, height: int):
    try:
        return gpu.types.GPUOffScreen(int(width), int(height), format="RGBA32F")
    except SystemError as error:
        raise GPUUnavailableError(gpu_unavailable_message(error)) from None


_COMPOSITE = {}


def composite_texture(texture, factor: int = 1, row: int = 0):
    """Blend an image texture over the bound framebuffer's viewport, premultiplied (ONE, ONE_MINUS_SRC_ALPHA):
    its texel (0, 0) at the framebuffer's pixel (0, row), each texel covering factor x factor pixels."""
    from gpu_extras.batch import batch_for_shader
    shader = _COMPOSITE.get("shader")
    if shader is None:
        info = gpu.types.GPUShaderCreateInfo()
        info.vertex_in(0, "VEC2", "pos")
        info.sampler(0, "FLOAT_2D", "image")
        info.push_constant("INT", "factor")
        info.push_constant("INT", "row")
        info.fragment_out(0, "VEC4", "color")
        info.vertex_source("void main() { gl_Position = vec4(pos, 0.0, 1.0); }")
        info.fragment_source("void main() { color = texelFetch(image, (ivec2(gl_FragCoord.xy) - ivec2(0, row)) / factor, 0); }")
        shader = _COMPOSITE["shader"] = gpu.shader.create_from_info(info)
        _COMPOSITE["batch"] = batch_for_shader(shader, "TRI_STRIP", {"pos": ((-1, -1), (1, -1), (-1, 1), (1, 1))})
    shader.bind()
    shader.uniform_sampler("image", texture)
    shader.uniform_int("factor", factor)
    shader.uniform_int("row", row)
    gpu.state.blend_set("ALPHA_PREMULT")
    gpu.state.depth_test_set("NONE")
    try:
        _COMPOSITE["batch"].draw(shader)
    finally:
        gpu.state.blend_set("NONE")
        gpu.shader.unbind()


_FB = {}


def fb_texture():
    """The F/B ramp table (shared by every pass; made on first use)."""
    tex = _FB.get("tex")
    if tex is None:
        table = tables.load_table(tables.RAMP)
        n = table.shape[0]
        tex = _FB["tex"] = gpu.types.GPUTexture((n, n), format="RG32F", data=float_buffer(table))
    return tex


def free_all():
    """Drop the shared GPU objects (unregister, file load)."""
    _FB.clear()
    _COMPOSITE.clear()
