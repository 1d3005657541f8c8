"""The projected-tetrahedra pass on Blender's ``gpu`` module (the viewport's and the engine's).

The same shared GLSL as the moderngl backend (``shaders/pt_vertex.glsl``,
``pt_fragment.glsl`` and the math they include), assembled by
`bivar.shaderlib`; what the moderngl interface files declare is declared
here in a ``GPUShaderCreateInfo`` instead:

- the per-cell data as an RGBA32F texture read by ``gl_InstanceID``
  (``iface_cells_texture.vert.glsl``: 13 texels per cell, in draw order);
- every uniform in one std140 uniform buffer (push constants are limited to
  128 bytes), reached through ``#define u_eye bv.eye.xyz`` and the like, so
  the shared files use their usual names;
- the F/B ramp table as an RG32F texture (sampled linearly, as ramp.glsl wants);
- flat varyings in one stage interface (Blender takes the last vertex of a
  primitive; every vertex of a cell carries the same values).

The declaration lines of the interface files are blanked (line numbers stay
right) and each one is checked against what this module declares, so a new
uniform in the shared GLSL is an error here, not a silent zero.

The pass culls with `bivar.core.transfer.visible_cells`, orders the cells
back to front with `bivar.core.visibility` (one order of all cells per view,
filtered by the culling mask, so a widget edit does not re-sort), draws one
instance per cell (12 vertices, back faces only) with premultiplied blending
(ONE, ONE_MINUS_SRC_ALPHA), and, for `GPUPass.render`, reads back an
RGBA32F offscreen: the image of `bivar.core.render.render_cpu` for the same
camera, within float32.

What is rebuilt when (the viewport's "only what changed"):

===================================  ==========================================
change                               rebuilt
===================================  ==========================================
object transform or mesh data        everything (a new `GPUPass`)
view (eye, direction, projection)    the order, the cell texture
widget ranges, 1D support, mode      the culling mask, the cell texture
widget types, count, emission, ...   the shader (cached per variant)
colours, opacities, shading, unit    the uniform buffer only
===================================  ==========================================
"""
from __future__ import annotations

import re
import time
from dataclasses import dataclass

import gpu
import numpy as np

from ..core.camera import Camera
from ..core.errors import BivarError
from ..core.integrate import MODES
from ..core.transfer import TransferFunctionError, visible_cells
from ..core.visibility import cell_adjacency, cell_centroids, visibility_order
from ..core import tables
from ..gl.renderer import (CELL_TEXELS, CELLS_PER_ROW, cell_records, program_defines, widget_masks,
                           widget_uniforms)
from ..shaderlib import ShaderError, assemble

#: Uniform name in the shared GLSL -> expression in the uniform buffer ``bv``.
UNIFORMS = {
    "u_eye": "bv.eye.xyz", "u_forward": "bv.forward.xyz", "u_right": "bv.right.xyz", "u_up": "bv.up.xyz",
    "u_proj": "bv.proj", "u_viewport": "bv.viewport.xy", "u_shading": "bv.shading",
    "u_near": "bv.misc.x", "u_unit": "bv.misc.y", "u_silhouette": "bv.misc.z",
    "u_n_parts": "int(bv.misc.w)", "u_clip_z": "bv.clip_z", "u_clip_w": "bv.clip_w",
    "u_wcolor": "bv.wcolor", "u_wregion": "bv.wregion", "u_wparam": "bv.wparam",
    "u_knot_s": "bv.knot_s", "u_knot_rgba": "bv.knot_rgba",
}
SAMPLERS = {"cell_table": 0, "fb_table": 1, "scene_depth": 2}
VARYINGS = {"v_p0": "VEC4", "v_p1": "VEC4", "v_p2": "VEC4", "v_p3": "VEC4", "v_s": "VEC4", "v_g": "VEC4",
            "v_nx": "VEC4", "v_ny": "VEC4", "v_nz": "VEC4", "v_anchor": "VEC3", "v_mask": "INT"}
OUTPUTS = {"frag_color"}
_HEAD = ("eye", "forward", "right", "up", "proj", "viewport", "shading", "misc", "clip_z", "clip_w")

_DECLARATION = re.compile(
    r"^\s*(?P<q>uniform|flat\s+out|flat\s+in|out|in)\s+(?P<type>\w+)\s+(?P<name>\w+)\s*(\[[^\]]*\])?\s*;\s*(//.*)?$")


class GPUUnavailableError(BivarError):
    """Blender's gpu module cannot draw here (no GPU context)."""


def gpu_unavailable_message(error) -> str:
    return (f"bivar cannot draw: Blender's gpu module has no GPU context here ({error}). "
            "Renders need a GPU context (any OpenGL 4.3 GPU or Mesa llvmpipe; in background mode "
            "Blender makes one only for render engines with bl_use_gpu_context).")


# ---------------------------------------------------------------------------
# Views

@dataclass
class View:
    """What the pass needs of a camera: eye, orthonormal basis, clip scales, size.

    ``proj`` is (x, y) scale to clip space: ``1 / (tan(fov/2) aspect), 1 / tan(fov/2)``
    for a perspective view, ``1 / half width, 1 / half height`` for an orthographic one.
    ``clip_rows`` (optional, world coordinates) are the z and w rows of the
    host's projection x view matrix and ``scene_depth`` the host's window
    depth, (height, width), row 0 at the bottom: with both, each ray ends at
    the scene's surface, so objects in front hide the volume and objects
    inside it cut the rays short, exactly.
    """

    position: np.ndarray
    forward: np.ndarray
    right: np.ndarray
    up: np.ndarray
    proj: tuple
    is_ortho: bool
    width: int
    height: int
    clip_rows: np.ndarray | None = None
    scene_depth: np.ndarray | None = None

    def basis(self):
        return self.forward, self.right, self.up

    @classmethod
    def from_camera(cls, camera: Camera) -> "View":
        forward, right, up = camera.basis()
        if camera.is_ortho:
            hw, hh = camera.ortho_height * camera.aspect / 2.0, camera.ortho_height / 2.0
            proj = (1.0 / hw, 1.0 / hh)
        else:
            t = camera.tan_half_fov()
            proj = (1.0 / (t * camera.aspect), 1.0 / t)
        return cls(np.array(camera.position, float), forward, right, up, proj, camera.is_ortho,
                   camera.width, camera.height)

    @classmethod
    def from_matrices(cls, view_matrix, projection, width: int, height: int, *, depth: bool = False) -> "View":
        """From a Blender view matrix (world to view) and projection (OpenGL conventions).

        Raises
        ------
        BivarError
            An off-centre projection (lens shift, a zoomed camera view), which
            the spec's pixel rays cannot express.
        """
        V = np.array(view_matrix, float).reshape(4, 4)
        P = np.array(projection, float).reshape(4, 4)
        if abs(P[0, 2]) > 1e-9 or abs(P[1, 2]) > 1e-9 or abs(P[0, 1]) > 1e-12 or abs(P[1, 0]) > 1e-12:
            raise BivarError("bivar draws centred projections only: set the camera's shift to 0")
        rot = V[:3, :3]
        scale = np.linalg.norm(rot, axis=1)
        rot = rot / scale[:, None]
        eye = -rot.T @ (V[:3, 3] / scale)
        right, up, forward = rot[0], rot[1], -rot[2]
        ortho = abs(P[3, 3]) > 0.5
        if ortho:
            # Blender's orthographic views start behind their eye point (negative clip start).
            near = (P[2, 3] + 1.0) / P[2, 2]   # z_view = -near maps to ndc -1
            if near < 0:
                eye = eye + near * forward
        return cls(eye, forward, right, up, (float(P[0, 0]), float(P[1, 1])), bool(ortho), int(width), int(height),
                   (P @ V)[2:4].copy() if depth else None)

    def key(self) -> tuple:
        return (tuple(np.round(self.position, 12)), tuple(np.round(self.forward, 12)), self.is_ortho)


# ---------------------------------------------------------------------------
# Shaders

def _strip_declarations(text: str, known: set) -> tuple:
    """Blank the interface declarations of an assembled source; return (text, names)."""
    names, out = set(), []
    for line in text.split("\n"):
        m = _DECLARATION.match(line)
        if m:
            name = m.group("name")
            if name not in known:
                raise ShaderError(f"the shared GLSL declares {m.group('q')} {m.group('type')} {name}, which the "
                                  "Blender backend (bivar/blender/gpu_pass.py) does not provide")
            names.add(name)
            out.append("")
        else:
            out.append(line)
    return "\n".join(out), names


def _typedef(defines: dict) -> str:
    fields = [f"vec4 {name};" for name in _HEAD]
    if "N_WIDGETS" in defines:
        n = defines["N_WIDGETS"]
        fields += [f"vec4 wcolor[{n}];", f"vec4 wregion[{n}];", f"vec4 wparam[{n}];"]
    if "N_KNOTS" in defines:
        n = defines["N_KNOTS"]
        fields += [f"float knot_s[{n}];", f"vec4 knot_rgba[{n}];"]
    return "struct BivarParams {\n  " + "\n  ".join(fields) + "\n};\n"


def shader_sources(defines: dict) -> tuple:
    """(vertex source, fragment source, typedef) for Blender: interface lines blanked."""
    vdefs = {k: defines[k] for k in ("ORTHO", "WIDGET_MASK") if k in defines}
    vdefs["CELLS_PER_ROW"] = CELLS_PER_ROW
    known = set(UNIFORMS) | set(SAMPLERS) | set(VARYINGS) | OUTPUTS
    vert = assemble("texture_pt.vert", defines=vdefs)
    frag = assemble("moderngl_pt.frag", defines=defines)
    vtext, _ = _strip_declarations(vert.text, known)
    ftext, _ = _strip_declarations(frag.text, known)
    return vert, vtext, frag, ftext, _typedef(defines)


def create_shader(defines: dict):
    vert, vtext, frag, ftext, typedef = shader_sources(defines)
    info = gpu.types.GPUShaderCreateInfo()
    info.typedef_source(typedef)
    info.uniform_buf(0, "BivarParams", "bv")
    for name, expr in UNIFORMS.items():
        info.define(name, expr)
    info.sampler(SAMPLERS["cell_table"], "FLOAT_2D", "cell_table")
    if "NEEDS_FB_TABLE" in defines:
        info.sampler(SAMPLERS["fb_table"], "FLOAT_2D", "fb_table")
    if "SCENE_DEPTH_CLIP" in defines:
        info.sampler(SAMPLERS["scene_depth"], "FLOAT_2D", "scene_depth")
    iface = gpu.types.GPUStageInterfaceInfo("bivar_pt_iface")
    for name, kind in VARYINGS.items():
        if name == "v_mask" and "WIDGET_MASK" not in defines:
            continue
        iface.flat(kind, name)
    info.vertex_out(iface)
    info.fragment_out(0, "VEC4", "frag_color")
    info.vertex_source(vtext)
    info.fragment_source(ftext)
    try:
        return gpu.shader.create_from_info(info)
    except Exception as error:
        raise ShaderError("GLSL compile/link failed in Blender's gpu module:\n"
                          + vert.explain(str(error)) + "\n" + frag.explain(str(error))) from None


def _float_buffer(array: np.ndarray):
    flat = np.ascontiguousarray(array, dtype=np.float32).ravel()
    buf = gpu.types.Buffer("FLOAT", max(flat.size, 1))
    np.asarray(buf)[:flat.size] = flat
    return buf


# ---------------------------------------------------------------------------

@dataclass
class PassStats:
    cells_total: int = 0
    cells_drawn: int = 0
    resorted: bool = False
    reuploaded: bool = False
    seconds: dict = None

    @property
    def cells_culled(self) -> int:
        return self.cells_total - self.cells_drawn

    @property
    def frame(self) -> float:
        return sum((self.seconds or {}).values())


def _cull_key(tf, mode) -> tuple:
    if mode == "1d":
        return ("1d", tuple(map(tuple, tf.transfer1d.support_intervals())))
    return (mode, tuple((w.region(), w.opacity > 0) for w in tf.widgets))


class GPUPass:
    """One mesh (already in world coordinates) ready to draw with any transfer function and view.

    Parameters
    ----------
    mesh : TetMesh
    order : {"mpvo", "levels", "centroid"}
    """

    def __init__(self, mesh, order: str = "mpvo"):
        self.mesh = mesh
        self.order_method = order
        self.records, self.origin, self.drawable = cell_records(mesh)
        self.drawable &= ~np.asarray(mesh.degenerate, bool)
        self.centroids = cell_centroids(mesh)
        from ..core.transfer import cell_value_boxes
        self.boxes = cell_value_boxes(mesh)
        n = int(self.drawable.sum())
        rows = -(-n // CELLS_PER_ROW)
        limit = gpu.capabilities.max_texture_size_get()
        if CELLS_PER_ROW * CELL_TEXELS > limit or rows > limit:
            raise BivarError(f"mesh too large for this GPU: {n:,} cells need a {CELLS_PER_ROW * CELL_TEXELS} x "
                             f"{rows} float texture, over its texture size limit {limit}")
        lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
        self.diag = float(np.linalg.norm(hi - lo)) or 1.0
        self._adjacency = None
        self._shaders = {}
        self._order_key = self._order = None
        self._cull_key = self._keep = None
        self._tex_key = None
        self._cell_tex = None
        self._n_instances = 0
        self._batch = None

    # ------------------------------------------------------------------ cached pieces
    def adjacency(self):
        if self._adjacency is None:
            self._adjacency = cell_adjacency(self.mesh, self.drawable)
        return self._adjacency

    def shader(self, defines):
        key = tuple(sorted((k, str(v)) for k, v in defines.items()))
        if key not in self._shaders:
            self._shaders[key] = create_shader(defines)
        return self._shaders[key]

    def batch(self):
        if self._batch is None:
            fmt = gpu.types.GPUVertFormat()
            self._batch = gpu.types.GPUBatch(type="TRIS", buf=gpu.types.GPUVertBuf(fmt, 12))
        return self._batch

    def _prepare(self, tf, view, mode, stats):
        seconds = stats.seconds
        clock = time.perf_counter()
        ckey = _cull_key(tf, mode)
        if ckey != self._cull_key:
            self._keep = visible_cells(self.mesh, tf, mode) & self.drawable
            self._cull_key = ckey
        stats.cells_total, stats.cells_drawn = self.mesh.n_tets, int(self._keep.sum())
        seconds["cull"] = time.perf_counter() - clock

        clock = time.perf_counter()
        okey = (view.key(), self.order_method)
        stats.resorted = okey != self._order_key
        if stats.resorted:
            self._order, _ = visibility_order(
                self.mesh, view, self.order_method, cells=np.nonzero(self.drawable)[0],
                adjacency=self.adjacency() if self.order_method != "centroid" else None, centroids=self.centroids)
            self._order_key = okey
        seconds["sort"] = time.perf_counter() - clock

        clock = time.perf_counter()
        mask_key = _cull_key(tf, "analytic") if mode != "1d" else None
        tkey = (okey, ckey, mask_key)
        stats.reuploaded = tkey != self._tex_key
        if stats.reuploaded:
            order = self._order[self._keep[self._order]]
            n = len(order)
            rows = max(1, -(-n // CELLS_PER_ROW))
            table = np.zeros((rows * CELLS_PER_ROW, CELL_TEXELS * 4), np.float32)
            table[:n, :48] = self.records[order]
            if mode != "1d":
                table[:n, 48] = widget_masks(tuple(b[order] for b in self.boxes), tf)
            self._cell_tex = gpu.types.GPUTexture((CELLS_PER_ROW * CELL_TEXELS, rows), format="RGBA32F",
                                                  data=_float_buffer(table))
            self._n_instances = n
            self._tex_key = tkey
        seconds["upload"] = time.perf_counter() - clock

    def _params(self, tf, view, mode, n_parts, defines) -> np.ndarray:
        head = np.zeros((len(_HEAD), 4), np.float64)
        head[0, :3] = view.position - self.origin
        head[1, :3], head[2, :3], head[3, :3] = view.forward, view.right, view.up
        sx, sy = view.proj
        head[4] = (sx, sy, 1.0 / sx, 1.0 / sy)
        head[5, :2] = (view.width, view.height)
        sh = tf.shading
        head[6] = (sh.ambient, sh.diffuse, sh.specular, sh.shininess)
        head[7] = (1e-6 * self.diag, tf.unit_distance, tf.silhouette_power, n_parts)
        if view.clip_rows is not None:
            # For points relative to the eye, as the fragment stage has them.
            rows = np.asarray(view.clip_rows, float)
            head[8:10, :3] = rows[:, :3]
            head[8:10, 3] = rows[:, 3] + rows[:, :3] @ view.position
        parts = [head]
        if "N_WIDGETS" in defines:
            colors, regions, params = widget_uniforms(tf)
            parts += [np.array(colors, float), np.array(regions, float), np.array(params, float)]
        if "N_KNOTS" in defines:
            knots = np.zeros((len(tf.transfer1d.s), 4))
            knots[:, 0] = tf.transfer1d.s
            parts += [knots, np.array(tf.transfer1d.rgba, float)]
        return np.concatenate(parts).astype(np.float32)

    # ------------------------------------------------------------------ drawing
    def draw(self, tf, view: View, *, mode: str = "analytic", n_parts: int = 10, stats: PassStats | None = None):
        """Draw into the bound framebuffer (blend, cull and depth state set here, restored after)."""
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
        if mode == "1d" and tf.transfer1d is None:
            raise TransferFunctionError("mode 1d needs a 1D Transfer Function node linked to the output")
        if mode == "approx" and not 1 <= int(n_parts) <= 64:
            raise BivarError(f"approx mode takes 1 to 64 segments per cell on the GPU, got {n_parts}")
        stats = stats if stats is not None else PassStats()
        stats.seconds = stats.seconds if stats.seconds is not None else {}
        defines = program_defines(tf, mode, view)
        if defines.get("EMPTY"):
            stats.cells_total, stats.cells_drawn = self.mesh.n_tets, 0
            return stats
        clip = view.clip_rows is not None and view.scene_depth is not None
        if clip:
            defines["SCENE_DEPTH_CLIP"] = True
        shader = self.shader(defines)
        self._prepare(tf, view, mode, stats)
        if not self._n_instances:
            return stats
        clock = time.perf_counter()
        if clip:
            # Made before the uniform buffer and the shader are bound: creating a
            # texture after binding the shader left nothing drawn.
            depth_texture = self._depth_texture(view.scene_depth)
        ubo = gpu.types.GPUUniformBuf(_float_buffer(self._params(tf, view, mode, int(n_parts), defines)))
        shader.bind()
        shader.uniform_block("bv", ubo)
        shader.uniform_sampler("cell_table", self._cell_tex)
        if "NEEDS_FB_TABLE" in defines:
            shader.uniform_sampler("fb_table", fb_texture())
        if clip:
            shader.uniform_sampler("scene_depth", depth_texture)
        gpu.state.blend_set("ALPHA_PREMULT")
        gpu.state.face_culling_set("FRONT")
        gpu.state.front_facing_set(False)
        gpu.state.depth_mask_set(False)
        gpu.state.depth_test_set("NONE")   # the scene's depth, if any, clips in the fragment stage
        try:
            self.batch().draw_instanced(shader, instance_start=0, instance_count=self._n_instances)
        finally:
            gpu.state.face_culling_set("NONE")
            gpu.state.blend_set("NONE")
            gpu.state.depth_test_set("NONE")
        stats.seconds["draw"] = time.perf_counter() - clock
        return stats

    @staticmethod
    def _depth_texture(depth: np.ndarray):
        depth = np.ascontiguousarray(depth, np.float32)
        return gpu.types.GPUTexture((depth.shape[1], depth.shape[0]), format="R32F", data=_float_buffer(depth))

    def render(self, tf, view: View, *, mode: str = "analytic", n_parts: int = 10,
               stats: PassStats | None = None) -> np.ndarray:
        """Render offscreen; (height, width, 4) float32 premultiplied RGBA, row 0 at the top."""
        stats = stats if stats is not None else PassStats()
        stats.seconds = stats.seconds if stats.seconds is not None else {}
        offscreen = make_offscreen(view.width, view.height)
        try:
            with offscreen.bind():
                fb = gpu.state.active_framebuffer_get()
                fb.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
                with gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
                    self.draw(tf, view, mode=mode, n_parts=n_parts, stats=stats)
                clock = time.perf_counter()
                image = read_pixels(fb, view.width, view.height)
                stats.seconds["readback"] = time.perf_counter() - clock
        finally:
            offscreen.free()
        return image


def read_pixels(fb, width: int, height: int) -> np.ndarray:
    buf = gpu.types.Buffer("FLOAT", width * height * 4)
    fb.read_color(0, 0, width, height, 4, 0, "FLOAT", data=buf)
    return np.asarray(buf).reshape(height, width, 4)[::-1].copy()


def make_offscreen(width: int, height: int):
    try:
        return gpu.types.GPUOffScreen(int(width), int(height), format="RGBA32F")
    except SystemError as error:
        raise GPUUnavailableError(gpu_unavailable_message(error)) from None


_FB = {}


def fb_texture():
    """The F/B ramp table (shared by every pass; made on first use)."""
    tex = _FB.get("tex")
    if tex is None:
        table = tables.load_table(tables.RAMP)
        n = table.shape[0]
        tex = _FB["tex"] = gpu.types.GPUTexture((n, n), format="RG32F", data=_float_buffer(table))
    return tex


def free_all():
    """Drop the shared GPU objects (unregister, file load)."""
    _FB.clear()
