"""The ray-casting path on Blender's ``gpu`` module (compute shaders, textures and images; Blender 4.2+).

The same frame as `bivar.gl.raycast` (moderngl) from the same plan
(`bivar.plan.FramePlanner.plan_rays`: the `RayTables`, the culling mask,
the uniform block, the program variant) and the same shader files
(addon/shaders/rays_*), whose data accessors are the texture variant of
`bivar.plan.interface.ray_accessors`. What differs is what the module
offers: storage buffers only from 5.3, no occlusion queries, no integer
texture upload. So:

- the per-mesh tables are the moderngl path's textures
  (`interface.RAY_CELL_TEXTURES`: RGBA32F 2D arrays, rows of
  `interface.CELLS_PER_ROW` cells, 5 texels of geometry, 6 of fields per
  cell; the neighbour slots as their int bits), the culling mask an R32F
  one of int bits; uploaded once per mesh (the mask when it changes);
- entry layers: the boundary faces that can reach one of the frame's pixel
  centres (`RayPlan.faces`, through an index buffer) are rasterized through a
  ``GPUFrameBuffer`` with an R32F (z) and an R32I (face) attachment and a
  DEPTH_COMPONENT32F depth texture, layer k keeping each pixel's nearest
  entry beyond layer k-1's; a small compute pass then copies the layer into layer
  k of an RG32F array texture (z, face as float bits) and marks a 1x1 R32UI
  image when any pixel has an entry: read back, an unmarked layer ends the
  peel (the occlusion query of the moderngl path);
- the walk: one compute invocation per pixel writes the premultiplied RGBA
  into an RGBA32F image and adds to a 3x1 R32UI image the rays lost, the
  cells visited and the rays that entered the mesh again while inside it;
  lost and overlapping rays refuse the frame by name, as on moderngl.

Limits: a mesh whose tables need more texture layers than the GPU has
(2048 layers of 262,144 cells on llvmpipe: 537M cells) is refused by name;
an image larger than the 2D texture size limit too. At most `MAX_LAYERS` entry layers; the
array grows (and the peel restarts) when a view needs more than it holds.
The tie limit of the entry layers' depth test is the moderngl path's (see
`bivar.gl.raycast`), with a float depth instead of 24 bits.
"""
from __future__ import annotations

import time
import warnings

import gpu
import numpy as np

from ..core.errors import BivarError
from ..plan import interface
from ..plan.rays import check_texture_size, texture_shape
from ..shaderlib import ShaderError, assemble

MAX_LAYERS = interface.RAY_MAX_LAYERS
#: Entry layers the array texture holds at first; it doubles when a view needs more.
FIRST_LAYERS = 8


class RayPathRefused(BivarError):
    """The ray path cannot draw this view exactly (PT can): ``auto`` then draws it with PT."""


def compute_available() -> bool:
    """Whether this GPU context runs compute shaders (the ray path's walk)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return bool(gpu.capabilities.compute_shader_support_get())


# ---------------------------------------------------------------------------
# Shaders

def _common_info(defines: dict, program: str):
    """A create-info with the uniform block, the short names, the FLOAT push constants (declared first:
    Blender 5.3 writes sampler units into the uniform at location 0, harmless for a FLOAT one) and the
    samplers a program of this variant reads."""
    info = gpu.types.GPUShaderCreateInfo()
    for declared, short, expr in interface.ray_push_constants(program):
        info.push_constant("FLOAT", declared)
        info.define(short, expr)
    info.typedef_source(interface.struct_source(defines) + interface.RAY_STRUCTS)
    info.uniform_buf(0, interface.BLOCK_TYPE, interface.BLOCK_NAME)
    for name, expr in interface.name_defines().items():
        info.define(name, expr)
    for name, binding in interface.samplers(defines):
        if name != "cell_table":
            info.sampler(binding, "FLOAT_2D", name)
    for name, slot, _, _, users in interface.RAY_CELL_TEXTURES:
        if program in users:
            info.sampler(slot, "FLOAT_2D_ARRAY", name)
    name, slot, kind, _, users = interface.RAY_ENTRY_TEXTURE
    if program in users:
        info.sampler(slot, kind, name)
    return info


def _compile(info, what: str, *sources):
    try:
        return gpu.shader.create_from_info(info)
    except Exception as error:
        raise ShaderError(f"ray {what} program: GLSL compile/link failed in Blender's gpu module:\n"
                          + "\n".join(src.explain(str(error)) for src in sources)) from None


def create_entry_shader(defines: dict):
    """The entry program (boundary faces -> z + face of the nearest entry beyond the last layer)."""
    vert = assemble("rays_entry.vert", defines=defines)
    frag = assemble("rays_entry.frag", defines=defines,
                    declarations=interface.ray_accessors("entry_fragment", "textures"))
    info = _common_info(defines, "entry_fragment")
    info.sampler(interface.RAY_PREV_LAYER[1], "FLOAT_2D", interface.RAY_PREV_LAYER[0])
    kinds = {"vec3": "VEC3", "int": "INT", "float": "FLOAT"}
    for slot, (name, kind, _) in enumerate(interface.RAY_ENTRY_ATTRIBUTES):
        info.vertex_in(slot, kinds[kind], name)
    iface = gpu.types.GPUStageInterfaceInfo("bivar_rays_entry_iface")
    iface.flat("INT", "v_face")
    info.vertex_out(iface)
    for slot, (name, kind) in enumerate(interface.RAY_ENTRY_OUTPUTS):
        info.fragment_out(slot, kinds[kind], name)
    if hasattr(info, "depth_write"):   # 4.5+; 4.2 takes gl_FragDepth without the declaration
        info.depth_write("ANY")
    info.vertex_source(vert.text)
    info.fragment_source(frag.text)
    return _compile(info, "entry", vert, frag)


def create_walk_shader(defines: dict):
    comp = assemble("rays_walk.comp", defines=defines, declarations=interface.ray_accessors("walk", "textures"))
    info = _common_info(defines, "walk")
    info.image(interface.RAY_IMAGE[1], "RGBA32F", "FLOAT_2D", interface.RAY_IMAGE[0], qualifiers={"WRITE"})
    info.image(interface.RAY_REPORT_IMAGE[1], "R32UI", "UINT_2D", interface.RAY_REPORT_IMAGE[0],
               qualifiers={"READ", "WRITE"})
    info.local_group_size(*interface.RAY_LOCAL_SIZE)
    info.compute_source(comp.text)
    return _compile(info, "walk", comp)


#: Layer k of the entry array from the framebuffer's targets; marks `layer_hit` if any pixel has an entry.
_COPY_SOURCE = """
void main()
{
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = textureSize(layer_z, 0);
    if (px.x >= size.x || px.y >= size.y) return;
    int face = texelFetch(layer_face, px, 0).x;
    imageStore(entries_out, ivec3(px, int(u_layer_f)), vec4(texelFetch(layer_z, px, 0).x, intBitsToFloat(face), 0, 0));
    if (face >= 0) imageStore(layer_hit, ivec2(0, 0), uvec4(1u));
}
"""


def create_copy_shader():
    info = gpu.types.GPUShaderCreateInfo()
    info.push_constant("FLOAT", "u_layer_f")
    info.sampler(0, "FLOAT_2D", "layer_z")
    info.sampler(1, "INT_2D", "layer_face")
    info.image(0, "RG32F", "FLOAT_2D_ARRAY", "entries_out", qualifiers={"WRITE"})
    info.image(1, "R32UI", "UINT_2D", "layer_hit", qualifiers={"WRITE"})
    info.local_group_size(*interface.RAY_LOCAL_SIZE)
    info.compute_source(_COPY_SOURCE)
    try:
        return gpu.shader.create_from_info(info)
    except Exception as error:
        raise ShaderError(f"ray layer copy program: GLSL compile failed in Blender's gpu module: {error}") from None


def float_buffer(array: np.ndarray, size: int = 0):
    """A ``gpu.types.Buffer`` of `array`'s values as float32, zero-padded to `size` floats: one copy
    (textures and uniform blocks of both passes take their data from these)."""
    flat = np.asarray(array, dtype=np.float32).reshape(-1)
    buf = gpu.types.Buffer("FLOAT", max(flat.size, size, 1))
    view = np.asarray(buf)
    view[:flat.size] = flat
    view[flat.size:] = 0.0
    return buf


def padded_texture(rows: np.ndarray, fmt: str):
    """`rows` ((h, w) or (h, w, channels), the framebuffer's bottom row first) as a `fmt` texture never a power
    of two wide or high (`non_power_of_two`): the spare row or column is zeros and never read."""
    h, w = rows.shape[:2]
    channels = rows.shape[2] if rows.ndim == 3 else 1
    size = (non_power_of_two(w), non_power_of_two(h))
    data = float_buffer(np.empty(0, np.float32), size[0] * size[1] * channels)   # zeros, written in place
    np.asarray(data).reshape(size[1], size[0], channels)[:h, :w] = rows.reshape(h, w, channels)
    return gpu.types.GPUTexture(size, format=fmt, data=data)


def program_key(defines: dict) -> tuple:
    """The key of a program variant in a pass's cache: its defines, in order."""
    return tuple(sorted((k, str(v)) for k, v in defines.items()))


def non_power_of_two(n: int) -> int:
    """The least size >= n that is not a power of two (see `GPURayCaster._size_targets`)."""
    while n & (n - 1) == 0:
        n += 1
    return n


def _groups(width: int, height: int) -> tuple:
    return -(-width // interface.RAY_LOCAL_SIZE[0]), -(-height // interface.RAY_LOCAL_SIZE[1])


def _read_uint(texture, count: int) -> np.ndarray:
    """The first `count` values of an R32UI texture (its ``read()`` is right for R32UI)."""
    return np.array(texture.read().to_list(), dtype=np.uint64).ravel()[:count]


# ---------------------------------------------------------------------------

class GPURayCaster:
    """The ray path for one `GPUPass`: its planner (`FramePlanner`), its mesh's tables.

    It holds the planner, not the pass: no reference cycle, so dropping the pass frees the GPU
    objects at once, while the GPU context lives (a cycle left them to the garbage collector at
    interpreter exit, after Blender freed the GPU module: SIGSEGV).
    """

    def __init__(self, planner):
        self.planner = planner
        self._programs = {}
        self._copy = None
        self._tables = None     # {"tables", "geo", "fld", "mask", "faces" (their vertices), "batch" (all of them)}
        self._targets = None    # per image size
        self._layers = FIRST_LAYERS

    @property
    def available(self) -> bool:
        return compute_available()

    def _program(self, defines):
        key = program_key(defines)
        if key not in self._programs:
            self._programs[key] = (create_entry_shader(defines), create_walk_shader(defines))
        if self._copy is None:
            self._copy = create_copy_shader()
        return self._programs[key]

    @staticmethod
    def _cell_texture(records: np.ndarray, texels: int, fmt: str):
        """(m, floats) float32 records -> a 2D array texture of rows of CELLS_PER_ROW cells, `texels` each
        (`bivar.plan.rays.texture_shape`), from one zero-padded copy."""
        per_row, (rows, layers) = interface.CELLS_PER_ROW, texture_shape(len(records))
        floats = records.size // max(len(records), 1)
        return gpu.types.GPUTexture((per_row * texels, rows), layers=layers, format=fmt,
                                    data=float_buffer(records, layers * rows * per_row * floats))

    def prepare(self, tables):
        """Upload a mesh's tables once (before planning a frame: a new upload makes the plan send the mask)."""
        while self.upload_step(tables):
            pass

    def uploaded(self) -> bool:
        """Whether every table of the planner's mesh is up (without building them, as `planner.rays` would)."""
        held = self._tables
        return held is not None and held["fld"] is not None and held["tables"] is self.planner._rays

    def upload_step(self, tables) -> bool:
        """Upload the next part of a mesh's tables (the geometry and the boundary faces, then the fields);
        False when all of them are there. The viewport spreads them over redraws (`GPUPass.upload_step`).
        A time series' next step shares the geometry's tables (`GPUPass.use_step`): only its fields go up."""
        last = self._tables
        if last is None or last["tables"] is not tables:
            check_texture_size(tables.n_cells, gpu.capabilities.max_texture_size_get(),
                               gpu.capabilities.max_texture_layers_get(), "in Blender")
            self.planner._ray_mask_key = None   # a new mask texture: the next plan sends the mask
            if last is not None and last["tables"].geo is tables.geo:
                self._tables = dict(last, tables=tables, fld=None, mask=None)
            else:
                vbo = self._face_vertices(tables) if tables.n_faces else None
                self._tables = {"tables": tables,
                                "geo": self._cell_texture(tables.geo, interface.RAY_GEO_TEXELS, "RGBA32F"),
                                "faces": vbo, "batch": None if vbo is None else gpu.types.GPUBatch(type="TRIS", buf=vbo),
                                "fld": None, "mask": None}
                return True
        if self._tables["fld"] is None:
            self._tables["fld"] = self._cell_texture(tables.fields, interface.RAY_FIELD_TEXELS, "RGBA32F")
            return True
        return False

    @staticmethod
    def _face_vertices(tables):
        """The boundary faces' vertices (`bivar.plan.rays.FACE_VERTEX`, three a face), with the entry program's
        attributes."""
        fmt = gpu.types.GPUVertFormat()
        for name, kind, _ in interface.RAY_ENTRY_ATTRIBUTES:
            if kind == "int":
                fmt.attr_add(id=name, comp_type="I32", len=1, fetch_mode="INT")
            else:
                fmt.attr_add(id=name, comp_type="F32", len=3, fetch_mode="FLOAT")
        vbo = gpu.types.GPUVertBuf(fmt, len(tables.faces))
        for (name, _, _), field in zip(interface.RAY_ENTRY_ATTRIBUTES, ("p", "q", "r", "face")):
            vbo.attr_fill(name, np.ascontiguousarray(tables.faces[field]))
        return vbo

    def _entry_batch(self, corners):
        """The triangles an entry layer draws: every boundary face, or those of `corners`
        (`RayPlan.entry_corners`, `RayPlan.next_layer_corners`: an index list over the same vertices), None
        where there are none."""
        if corners is None or self._tables["faces"] is None:
            return self._tables["batch"]
        if len(corners) == 0:
            return None
        return gpu.types.GPUBatch(type="TRIS", buf=self._tables["faces"],
                                  elem=gpu.types.GPUIndexBuf(type="TRIS", seq=corners))

    def _size_targets(self, width: int, height: int):
        limit = gpu.capabilities.max_texture_size_get()
        if width > limit or height > limit:
            raise BivarError(f"image {width} x {height} is over this GPU's 2D texture size limit ({limit}, "
                             "max_texture_size) for the ray path; render in tiles or use method pt")
        if self._targets is None or self._targets["size"] != (width, height) \
                or self._targets["layers"] != self._layers:
            # The region's pixels in the corner of textures never a power of two wide or high: llvmpipe
            # compiles a program anew (400-550 ms) for each combination of power-of-two sizes it meets, and the
            # viewport's previews and tiles take every size. The extra row and column hold no entry and are
            # never read back.
            size = (non_power_of_two(width), non_power_of_two(height))
            z = [gpu.types.GPUTexture(size, format="R32F") for _ in range(2)]
            face = [gpu.types.GPUTexture(size, format="R32I") for _ in range(2)]
            depth = gpu.types.GPUTexture(size, format="DEPTH_COMPONENT32F")
            image = gpu.types.GPUTexture(size, format="RGBA32F")
            self._targets = {"size": (width, height), "layers": self._layers, "z": z, "face": face,
                             "depth": depth, "image": image,
                             "entries": gpu.types.GPUTexture(size, layers=self._layers, format="RG32F"),
                             "hit": gpu.types.GPUTexture((1, 1), format="R32UI"),
                             "report": gpu.types.GPUTexture((interface.RAY_REPORT_SLOTS, 1), format="R32UI")}
        return self._targets

    # ------------------------------------------------------------------ frame
    def _peel(self, entry, ubo, targets, width, height, plan) -> int:
        """Rasterize the entry layers of `plan`'s faces into `targets["entries"]`; the number of layers, or -1
        when the array holds fewer than this view needs (it then grows and the caller starts again)."""
        corners = plan.entry_corners
        batch = self._entry_batch(corners)
        if batch is None:
            return 0
        drawn = plan.tables.n_faces if corners is None else len(corners)
        plan.stats.layer_faces = []
        gx, gy = _groups(width, height)
        # Frame buffers are made per frame: unlike textures, GL does not share them between contexts, and
        # renders (the engine's GPU context) and the viewport (the window's) draw in different ones.
        fbos = [gpu.types.GPUFrameBuffer(depth_slot=targets["depth"], color_slots=(targets["z"][k], targets["face"][k]))
                for k in range(2)]
        for k in range(MAX_LAYERS + 1):
            fbo = fbos[k % 2]
            # z beyond every entry (a pixel without one this layer stays without one), face -1.
            targets["z"][k % 2].clear(format="FLOAT", value=(3.0e38,))
            targets["face"][k % 2].clear(format="INT", value=(-1,))
            targets["hit"].clear(format="UINT", value=(0,))
            with fbo.bind():
                fbo.clear(depth=1.0)
                gpu.state.viewport_set(0, 0, width, height)
                gpu.state.depth_test_set("LESS")
                gpu.state.depth_mask_set(True)
                gpu.state.blend_set("NONE")
                gpu.state.face_culling_set("NONE")
                entry.bind()
                entry.uniform_block(interface.BLOCK_NAME, ubo)
                entry.uniform_sampler("geo_tex", self._tables["geo"])
                entry.uniform_sampler(interface.RAY_PREV_LAYER[0], targets["z"][(k + 1) % 2])
                entry.uniform_float("u_peel_f", float(k > 0))
                try:
                    batch.draw(entry)
                finally:
                    gpu.state.depth_test_set("NONE")
                    gpu.state.depth_mask_set(False)
                    gpu.shader.unbind()
            # Into array layer k; a layer the array has no room for is written past its end (dropped by
            # imageStore) and only marks whether it has entries.
            self._copy_layer(targets, k, gx, gy)
            if _read_uint(targets["hit"], 1)[0] == 0:
                return k
            if k == MAX_LAYERS:
                raise BivarError(f"the ray path peels at most {MAX_LAYERS} entry layers and a ray here enters "
                                 "the mesh more often; use method pt")
            if k >= self._layers:
                return -1
            plan.stats.layer_faces.append(drawn)
            # The pixels that took an entry: their z (face -1 elsewhere, but an R32I texture's read() is
            # garbage), read through the frame buffer into a flat buffer, rows from the bottom.
            z = gpu.types.Buffer("FLOAT", width * height)
            fbo.read_color(0, 0, width, height, 1, 0, "FLOAT", data=z)
            corners = plan.next_layer_corners(np.asarray(z).reshape(height, width) < 1.0e38, drawn)
            if corners is not None:
                batch, drawn = self._entry_batch(corners), len(corners)
                if batch is None:
                    return k + 1
        return MAX_LAYERS   # not reached: the loop returns or raises

    def _copy_layer(self, targets, k, gx, gy):
        copy = self._copy
        copy.bind()
        copy.uniform_sampler("layer_z", targets["z"][k % 2])
        copy.uniform_sampler("layer_face", targets["face"][k % 2])
        copy.image("entries_out", targets["entries"])
        copy.image("layer_hit", targets["hit"])
        copy.uniform_float("u_layer_f", float(k))
        gpu.compute.dispatch(copy, gx, gy, 1)
        gpu.shader.unbind()

    def _take_tables(self, plan):
        """The plan's mesh tables up (`prepare`) and the culling mask it sends (once per change)."""
        self.prepare(plan.tables)
        if plan.mask is not None:
            self._tables["mask"] = self._cell_texture(np.ascontiguousarray(plan.mask, np.int32).view(np.float32),
                                                      1, "R32F")
            plan.mask = None

    def compile_step(self, plan) -> bool:
        """Compile `plan`'s programs and upload its culling mask ahead of its frame; whether it compiled (then
        the viewport gives it a redraw of its own: 28 ms and more of the Blunt Fin's first preview)."""
        compiled = program_key(plan.defines) not in self._programs
        self._program(plan.defines)
        self._take_tables(plan)
        return compiled

    def render(self, plan, *, fb_table=None, scene_depth=None):
        """Draw a `RayPlan`; returns its RGBA32F image texture and the frame buffer reading it
        (the caller reads it back or composites it). ``plan.stats`` gets the layers and cell visits, and
        with ``ROW_REPORT`` in the plan's defines each row's (`FrameStats.row_steps`)."""
        stats = plan.stats
        _, _, width, height = plan.rect
        entry, walk = self._program(plan.defines)
        clock = time.perf_counter()
        self._take_tables(plan)
        if self._tables["mask"] is None:
            raise BivarError("the ray path has no culling mask for this mesh (prepare() before planning)")
        ubo = gpu.types.GPUUniformBuf(float_buffer(plan.uniforms))
        stats.seconds["upload"] = time.perf_counter() - clock
        clock = time.perf_counter()
        while True:
            targets = self._size_targets(width, height)
            layers = self._peel(entry, ubo, targets, width, height, plan)
            if layers >= 0:
                break
            self._layers = min(2 * self._layers, MAX_LAYERS)
        stats.seconds["entry"] = time.perf_counter() - clock

        clock = time.perf_counter()
        targets["report"].clear(format="UINT", value=(0,))
        walk.bind()
        walk.uniform_block(interface.BLOCK_NAME, ubo)
        walk.uniform_sampler("geo_tex", self._tables["geo"])
        walk.uniform_sampler("fld_tex", self._tables["fld"])
        walk.uniform_sampler("mask_tex", self._tables["mask"])
        walk.uniform_sampler("entries", targets["entries"])
        if fb_table is not None:
            walk.uniform_sampler("fb_table", fb_table)
        if scene_depth is not None:
            walk.uniform_sampler("scene_depth", scene_depth)
        walk.image(interface.RAY_IMAGE[0], targets["image"])
        walk.image(interface.RAY_REPORT_IMAGE[0], targets["report"])
        # Push constants after every uniform_sampler (Blender 5.3's location-0 quirk).
        walk.uniform_float("u_layers_f", float(layers))
        walk.uniform_float("u_eye_cell_f", float(plan.eye_cell))
        gpu.compute.dispatch(walk, *_groups(width, height), 1)
        gpu.shader.unbind()
        rows = "ROW_REPORT" in plan.defines and height <= interface.RAY_REPORT_MAX_ROWS
        report = _read_uint(targets["report"], interface.RAY_REPORT_ROWS + (2 * height if rows else 0))
        lost, visited, overlapping = (int(v) for v in report[:3])
        if rows:   # rows from the top, as the image
            stats.row_steps = report[interface.RAY_REPORT_ROWS:].reshape(height, 2)[::-1].astype(np.float64)
        stats.seconds["walk"] = time.perf_counter() - clock
        stats.ray_layers, stats.cells_visited = layers, visited
        if lost:
            raise BivarError(f"the ray path lost {lost} rays (a walk that made no progress); this image is not "
                             "exact: use method pt and report this")
        if overlapping:
            raise RayPathRefused(f"the ray path cannot draw this view: {overlapping} rays enter the mesh again "
                                 "while inside it (overlapping cells, which a walk through face neighbours does not "
                                 "see); use method pt")
        return targets["image"], gpu.types.GPUFrameBuffer(color_slots=(targets["image"],))
