"""The ray-casting path on moderngl (OpenGL 4.3: compute shaders and storage buffers).

What to draw comes from `bivar.plan.FramePlanner.plan_rays` (the per-mesh
`bivar.plan.rays.RayTables`, the culling mask, the uniform block, the
program variant); the shaders are addon/shaders/rays_*, declared by
`bivar.plan.interface.ray_declarations`. The tables are uploaded once per
mesh (the mask when it changes) into the textures Blender's path reads too
(`interface.RAY_CELL_TEXTURES`). Per frame:

1. entry layers: the mesh's boundary faces that can reach one of the frame's
   pixel centres and that some ray may enter by (`RayPlan.faces`) are rasterized
   into an R32F (z) + R32I (face) target with a depth test, once per layer; layer
   k keeps each pixel's nearest entry beyond layer k-1's, and draws only the faces
   that can reach a pixel that took an entry in layer k-1
   (`RayPlan.next_layer_corners`). Peeling stops at the first
   empty layer (an occlusion query); each layer is copied into two storage
   buffers (GPU to GPU), which hold FIRST_LAYERS layers at first and double
   when the peel reaches their end;
2. the walk: one compute invocation per pixel (``rays_walk.glsl``) writes
   the premultiplied RGBA into an RGBA32F image, and counts in a small
   buffer the rays it lost and those that entered the mesh again while
   inside it (overlapping cells; both refused here, never drawn silently
   wrong), and the cells visited.

A context without OpenGL 4.3 has no ray path (`available` is False).

Known limit, not detected: the depth test that picks each layer's nearest
entry has 24 bits over [-lmax, lmax] (a quantum of about 1.2e-7 of the eye's
distance), and the peel keeps only entries beyond the last layer's exact z.
Two entries of one pixel within a quantum may therefore be kept farther
first, and the nearer one is then never kept. For a mesh without
overlapping cells that loses at most a quantum's length of the ray (an entry,
an exit and an entry within it), except where the two are the same point (a
ray exactly through an edge of the boundary) and the kept one's cell has
its other face there on the boundary too: the walk then leaves at once and
the ray misses the cells behind that point. None of the samples' views shows
it (docs/performance.md); a float depth target (a second pass per layer that
takes the face at the exact minimum z) would close it. Within ENTRY_TIE_DEPTH
(rays_entry_fragment.glsl) the depth also prefers the entry whose crossing lies
inside its triangle over one the slack let in beside it (coplanar faces at a
seam cross the ray at the same z).
"""
from __future__ import annotations

import json
import time

import numpy as np

from ..plan import interface
from ..plan.rays import check_texture_size, texture_shape
from ..shaderlib import ShaderError, assemble

PREAMBLE = "#version 430 core"
MAX_LAYERS = interface.RAY_MAX_LAYERS
#: Entry layers the buffers hold at first; they double (to MAX_LAYERS) when a view needs more.
FIRST_LAYERS = 4


def build_ray_sources(defines: dict) -> tuple:
    """(entry vertex, entry fragment, walk) `ShaderSource` of a program variant for GLSL 4.3."""
    return tuple(assemble(name, preamble=PREAMBLE, defines=defines,
                          declarations=interface.ray_declarations(program, defines))
                 for name, program in (("rays_entry.vert", "entry_vertex"), ("rays_entry.frag", "entry_fragment"),
                                       ("rays_walk.comp", "walk")))


def _write_cells(texture, records: np.ndarray):
    """Write (m, floats) float32 records into a per-cell array texture from the array itself (no padded
    copy): the whole layers, then the last layer's whole rows, then its last row's cells."""
    per_row, m = interface.CELLS_PER_ROW, len(records)
    records = np.ascontiguousarray(records.reshape(m, -1))
    width, rows = texture.width, texture.height
    per_layer = rows * per_row
    layers, rest = divmod(m, per_layer)
    if layers:
        texture.write(records[:layers * per_layer], viewport=(0, 0, 0, width, rows, layers))
    done = layers * per_layer
    if rest >= per_row:
        texture.write(records[done:done + rest // per_row * per_row], viewport=(0, 0, layers, width, rest // per_row, 1))
    done += rest // per_row * per_row
    if m > done:
        texture.write(records[done:], viewport=(0, rest // per_row, layers, (m - done) * (width // per_row), 1, 1))


class GLRayCaster:
    """The ray path for one `GLRenderer` (its context, its planner)."""

    def __init__(self, renderer):
        self.renderer = renderer
        self.ctx = renderer.ctx
        self._active = renderer._active
        self._programs = {}
        self._buffers = None
        self._size = None
        self._targets = ()

    @property
    def available(self) -> bool:
        with self._active:
            return self.ctx.version_code >= 430

    def _program(self, defines):
        key = json.dumps(defines, sort_keys=True)
        if key not in self._programs:
            vert, frag, comp = build_ray_sources(defines)
            with self._active:
                try:
                    entry = self.ctx.program(vertex_shader=vert.text, fragment_shader=frag.text)
                except Exception as error:   # moderngl.Error: the compiler log
                    raise ShaderError("ray entry program: compile/link failed:\n"
                                      + frag.explain(vert.explain(str(error)))) from None
                try:
                    walk = self.ctx.compute_shader(comp.text)
                except Exception as error:
                    raise ShaderError("ray walk program: compile failed:\n" + comp.explain(str(error))) from None
                self._programs[key] = (entry, walk)
        return self._programs[key]

    def _upload_tables(self, tables):
        if self._buffers is None or self._buffers["tables"] is not tables:
            self._release_buffers()
            ctx = self.ctx
            check_texture_size(tables.n_cells, ctx.info["GL_MAX_TEXTURE_SIZE"], ctx.info["GL_MAX_ARRAY_TEXTURE_LAYERS"],
                               "on this OpenGL context")
            faces = tables.faces if tables.n_faces else np.zeros(3, tables.faces.dtype)
            rows, layers = texture_shape(tables.n_cells)
            textures = {}
            for name, _, texels, fmt, _ in interface.RAY_CELL_TEXTURES:
                textures[name] = ctx.texture_array((interface.CELLS_PER_ROW * texels, rows, layers),
                                                   4 if fmt == "RGBA32F" else 1, dtype="f4")
                textures[name].filter = (0x2600, 0x2600)   # NEAREST (texelFetch)
            self._buffers = {"tables": tables, **textures,
                             "faces": ctx.buffer(np.ascontiguousarray(faces)), "report": ctx.buffer(reserve=12),
                             "vao": {}, "subset": ctx.buffer(reserve=4), "subset_vao": {}}
            _write_cells(textures["geo_tex"], tables.geo)
            _write_cells(textures["fld_tex"], tables.fields)
            self.renderer.planner._ray_mask_key = None   # a new mask texture: the next plan sends the mask

    def _entry_vertex_array(self, entry, corners, n_faces: int) -> tuple:
        """(vertex array, vertices) of the boundary faces an entry layer draws: all `n_faces`, or those of
        `corners` (`RayPlan.entry_corners`, `RayPlan.next_layer_corners`) through an index buffer over the
        same vertices, kept and grown."""
        buffers, ctx = self._buffers, self.ctx
        fmt = " ".join(f for _, _, f in interface.RAY_ENTRY_ATTRIBUTES)
        content = [(buffers["faces"], fmt, *(n for n, _, _ in interface.RAY_ENTRY_ATTRIBUTES))]
        if corners is None:
            if id(entry) not in buffers["vao"]:
                buffers["vao"][id(entry)] = ctx.vertex_array(entry, content)
            return buffers["vao"][id(entry)], 3 * n_faces
        if not len(corners):
            return None, 0
        if buffers["subset"].size < max(corners.nbytes, 4):
            for vao in buffers["subset_vao"].values():
                vao.release()
            buffers["subset"].release()
            buffers["subset"], buffers["subset_vao"] = ctx.buffer(reserve=2 * corners.nbytes), {}
        buffers["subset"].write(corners)
        if id(entry) not in buffers["subset_vao"]:
            buffers["subset_vao"][id(entry)] = ctx.vertex_array(entry, content, index_buffer=buffers["subset"],
                                                                index_element_size=4)
        return buffers["subset_vao"][id(entry)], corners.size

    def _release_buffers(self):
        if self._buffers is not None:
            for vao in (*self._buffers["vao"].values(), *self._buffers["subset_vao"].values()):
                vao.release()
            for name in ("geo_tex", "fld_tex", "mask_tex", "faces", "subset", "report"):
                self._buffers[name].release()
            self._buffers = None

    def _layer_targets(self, width, height):
        if self._size != (width, height):
            # Released after the new ones exist: moderngl re-binds the last framebuffer.
            old = self._targets + self._entry_buffers()
            ctx = self.ctx
            z = [ctx.texture((width, height), 1, dtype="f4") for _ in range(2)]
            face = [ctx.texture((width, height), 1, dtype="i4") for _ in range(2)]
            for tex in z + face:
                tex.filter = (0x2600, 0x2600)   # NEAREST (texelFetch)
            depth = ctx.depth_renderbuffer((width, height))
            fbos = [ctx.framebuffer(color_attachments=[z[k], face[k]], depth_attachment=depth) for k in range(2)]
            image = ctx.texture((width, height), 4, dtype="f4")
            self._layer = {"z": z, "fbo": fbos, "image": image, "query": ctx.query(samples=True), "capacity": 0}
            self._targets = (*z, *face, depth, *fbos, image)
            self._size = (width, height)
            self._grow_entries(FIRST_LAYERS)
            fbos[0].use()
            for obj in old:
                obj.release()
            _ = ctx.error   # a re-bind of a released framebuffer is not this frame's error
        return self._layer

    def _entry_buffers(self) -> tuple:
        return (self._layer["entry_z"], self._layer["entry_face"]) if self._size is not None else ()

    def _grow_entries(self, layers):
        """Entry buffers of ``layers`` layers, keeping the ones read so far (all the old capacity:
        it grows when the peel reaches it). Sized for what the views need rather than for
        MAX_LAYERS, which is 512 B a pixel (1 GB at 1920 x 1080) where most views need a few."""
        layer, (width, height) = self._layer, self._size
        kept = 4 * layer["capacity"] * width * height
        for name in ("entry_z", "entry_face"):
            old, layer[name] = layer.get(name), self.ctx.buffer(reserve=4 * layers * width * height)
            if old is not None:
                self.ctx.copy_buffer(layer[name], old, size=kept)
                old.release()
        layer["capacity"] = layers

    def render(self, plan, fb_table, ubo) -> np.ndarray:
        """Draw a `RayPlan` whose uniforms are in `ubo`; (h, w, 4) float32, row 0 at the top."""
        import moderngl

        from .context import GLRenderError, RayPathRefused

        stats = plan.stats
        _, _, width, height = plan.rect
        if plan.empty:
            return np.zeros((height, width, 4), np.float32)
        entry, walk = self._program(plan.defines)
        clock = time.perf_counter()
        with self._active:
            ctx = self.ctx
            _ = ctx.error   # errors of earlier GL users of this context are not ours
            self._upload_tables(plan.tables)
            buffers = self._buffers
            if plan.mask is not None:
                _write_cells(buffers["mask_tex"], np.ascontiguousarray(plan.mask, np.int32).view(np.float32))
            buffers["report"].write(np.zeros(3, np.uint32).tobytes())
            layer = self._layer_targets(width, height)
            stats.seconds["upload"] = time.perf_counter() - clock

            clock = time.perf_counter()
            ubo.bind_to_uniform_block(0)
            for name, slot, _, _, _ in interface.RAY_CELL_TEXTURES:
                buffers[name].use(location=slot)
            vao, vertices = self._entry_vertex_array(entry, plan.entry_corners, plan.tables.n_faces)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
            ctx.depth_func = "<"
            pixels = width * height
            no_face = np.full(pixels, -1, np.int32).tobytes()
            layers = 0
            if vertices:
                for k in range(MAX_LAYERS + 1):
                    fbo = layer["fbo"][k % 2]
                    fbo.use()
                    fbo.viewport = (0, 0, width, height)
                    # z beyond every entry (a pixel without one this layer stays without one), face -1.
                    fbo.clear(3.0e38, 0.0, 0.0, 0.0, depth=1.0)
                    fbo.color_attachments[1].write(no_face)
                    entry["u_peel"].value = int(k > 0)
                    if k > 0:
                        layer["z"][(k - 1) % 2].use(location=interface.RAY_PREV_LAYER[1])
                    with layer["query"]:
                        vao.render(moderngl.TRIANGLES, vertices=vertices)
                    if layer["query"].samples == 0:
                        break
                    if k == MAX_LAYERS:
                        raise GLRenderError(f"the ray path peels at most {MAX_LAYERS} entry layers and a ray here "
                                            "enters the mesh more often; use --method pt")
                    if k == layer["capacity"]:
                        self._grow_entries(min(2 * k, MAX_LAYERS))
                    fbo.read_into(layer["entry_z"], components=1, attachment=0, dtype="f4", write_offset=4 * k * pixels)
                    fbo.read_into(layer["entry_face"], components=1, attachment=1, dtype="i4",
                                  write_offset=4 * k * pixels)
                    layers += 1
                    stats.layer_faces.append(vertices // 3)
                    entered = np.frombuffer(layer["entry_face"].read(size=4 * pixels, offset=4 * k * pixels),
                                            np.int32).reshape(height, width) >= 0
                    corners = plan.next_layer_corners(entered, vertices // 3)
                    if corners is not None:
                        vao, vertices = self._entry_vertex_array(entry, corners, plan.tables.n_faces)
                        if not vertices:
                            break
            ctx.disable(moderngl.DEPTH_TEST)
            ctx.finish()
            stats.seconds["entry"] = time.perf_counter() - clock

            clock = time.perf_counter()
            for name, buf in (("entry_z", layer["entry_z"]), ("entry_face", layer["entry_face"]),
                              ("ray_report", buffers["report"])):
                buf.bind_to_storage_buffer(interface.RAY_BUFFER_BINDING[name])
            layer["image"].bind_to_image(interface.RAY_IMAGE[1], read=False, write=True)
            if plan.needs_fb_table:
                fb_table.use(location=interface.SAMPLER_BINDING["fb_table"])
            walk["u_layers"].value = layers
            walk["u_eye_cell"].value = int(plan.eye_cell)
            ctx.memory_barrier()
            walk.run(-(-width // interface.RAY_LOCAL_SIZE[0]), -(-height // interface.RAY_LOCAL_SIZE[1]))
            ctx.memory_barrier()
            ctx.finish()
            stats.seconds["walk"] = time.perf_counter() - clock
            clock = time.perf_counter()
            raw = layer["image"].read()
            lost, visited, overlapping = np.frombuffer(buffers["report"].read(), np.uint32)
            gl_error = ctx.error
        stats.ray_layers, stats.cells_visited = layers, int(visited)
        if gl_error != "GL_NO_ERROR":
            raise GLRenderError(f"OpenGL reported {gl_error} during the ray path's frame; use --method pt")
        if lost:
            raise GLRenderError(f"the ray path lost {int(lost)} rays (a walk that made no progress); "
                                "this image is not exact: use --method pt and report this")
        if overlapping:
            raise RayPathRefused(f"the ray path cannot draw this view: {int(overlapping)} rays enter the mesh again "
                                 "while inside it (overlapping cells, which a walk through face neighbours does not "
                                 "see); use --method pt")
        image = np.frombuffer(raw, np.float32).reshape(height, width, 4)[::-1].copy()
        stats.seconds["readback"] = time.perf_counter() - clock
        return image

    def release(self):
        with self._active:
            self._release_buffers()
            for obj in self._targets + self._entry_buffers():
                obj.release()
            for entry, walk in self._programs.values():
                entry.release()
                walk.release()
        self._targets, self._size, self._programs = (), None, {}
