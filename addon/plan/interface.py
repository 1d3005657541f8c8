"""The projected-tetrahedra pass's interface, declared once.

Every name the shared GLSL (``addon/shaders/``) reads from outside is in one of the
tables below; both GPU backends are generated from them:

- moderngl: :func:`glsl_declarations` writes the declarations (a std140
  uniform block, samplers, flat varyings, the output) in front of the shader
  files;
- Blender's ``gpu`` module: `bivar.blender.gpu_pass` feeds the same tables to
  a ``GPUShaderCreateInfo`` (``typedef_source``, ``uniform_buf``,
  ``sampler``, ``GPUStageInterfaceInfo.flat``, ``define``);
- the CPU side: :func:`pack_uniforms` lays out the uniform block, and
  :data:`CELL_TEXELS` / :data:`CELLS_PER_ROW` the cell texture, for both.

All uniforms live in one std140 block ``bv`` of vec4 rows (Blender's push
constants are limited to 128 bytes, and vec4 rows have one layout
everywhere); the shader files use the short names (``u_eye``), which are
``#define``\\ s of block members. Which optional members exist is decided by
the program's defines, so one table serves every variant.
"""
from __future__ import annotations

import numpy as np

#: Cells per texture row and RGBA32F texels per cell in the cell texture
#: (3 for the positions, 4 face planes, 5 linear fields, 1 for the widget mask).
CELLS_PER_ROW = 1024   # a power of two (the ray accessors shift and mask)
CELL_TEXELS = 13
FLOATS_PER_CELL = 48   # what `bivar.plan.cells` stores per cell (texels 0..11)
VERTICES_PER_CELL = 6  # one triangle strip per instance (addon/shaders/pt_vertex.glsl)

#: The uniform block, row by row: (member, GLSL type, rows, present when).
#: ``rows`` is an int or the name of the define holding the array length.
#: ``when`` is None (always) or the define that enables the member.
BLOCK = (
    ("eye", "vec4", 1, None),          # xyz: the eye in the cell frame (relative to the mesh centre)
    ("forward", "vec4", 1, None),      # the camera basis in world space (orthonormal)
    ("right", "vec4", 1, None),
    ("up", "vec4", 1, None),
    ("proj", "vec4", 1, None),         # x, y scale to clip space; z, w their inverses
    ("viewport", "vec4", 1, None),     # full image width, height; depth-texture scale; 0
    ("tile", "vec4", 1, None),         # clip-space scale (x, y) and offset (z, w) of the drawn region
    ("origin", "vec4", 1, None),       # xy: pixel offset of the drawn region; zw: lens shift (View.ndc_shift)
    ("to_local", "vec4", 3, None),     # rows of A^-1: world directions -> cell frame
    ("to_world", "vec4", 3, None),     # rows of A: cell frame -> world directions
    ("shading", "vec4", 1, None),      # ambient, diffuse, specular, shininess
    ("misc", "vec4", 1, None),         # near, unit distance, silhouette power, approx parts
    # The pixel rays near the mesh (cell frame): the ray through pixel coordinates (px, py) passes
    # through ray_c0 + (2 px - width) ray_a + (2 py - height) ray_b (half-pixel steps, see
    # camera_ray.glsl), on the plane through the mesh centre normal to the view axis; ray_c0.w is
    # that plane's depth.
    ("ray_c0", "vec4", 1, None),
    ("ray_a", "vec4", 1, None),
    ("ray_b", "vec4", 1, None),
    ("clip_z", "vec4", 1, "SCENE_DEPTH_CLIP"),   # the rows whose ratio is the mapped scene depth
    ("clip_w", "vec4", 1, "SCENE_DEPTH_CLIP"),   # (View.clip_rows, for eye-relative world points)
    ("depth_map", "vec4", 1, "SCENE_DEPTH_CLIP"),   # xy: scale, offset of the stored depth (View.depth_map)
    ("view_range", "vec4", 1, "VIEW_RANGE"),     # xy: the view depths rays start and end at (clip start, end)
    ("wcolor", "vec4", "N_WIDGETS", "N_WIDGETS"),
    ("wregion", "vec4", "N_WIDGETS", "N_WIDGETS"),
    ("wparam", "vec4", "N_WIDGETS", "N_WIDGETS"),
    # Colour ramps along s: per widget x = first knot, y = knot count (0: the constant colour); the knots.
    ("wramp", "vec4", "N_WIDGETS", "COLOR_RAMP"),
    ("cramp_s", "float", "N_CRAMP", "COLOR_RAMP"),
    ("cramp_rgb", "vec4", "N_CRAMP", "COLOR_RAMP"),
    # Approx mode with an error bound: eps, w_sigma, w_q (bivar.core.integrate.approx_budget); per
    # widget its colour's largest component, slope and curvature in s (approx_widget_rows).
    ("approx", "vec4", 1, "APPROX_ERROR"),
    ("wapprox", "vec4", "N_WIDGETS", "APPROX_ERROR"),
    ("knot_s", "float", "N_KNOTS", "N_KNOTS"),   # std140: a float array's stride is a vec4 row
    ("knot_rgba", "vec4", "N_KNOTS", "N_KNOTS"),
    # The ray caster: x: view depth scale of the entry layers' depth test; y: how far (cell frame) a
    # boundary face's crossing may lie outside its cell's other planes; z: how far (z) behind the exit
    # point a re-entry may start; w: exits this close (z) are a tie.
    ("rays", "vec4", 1, "RAY_CAST"),
    # Sort-last bricks (bivar.core.bricks): xyz the brick's half-open box in the cell frame (+-inf outside).
    ("brick_lo", "vec4", 1, "BRICK_BOX"),
    ("brick_hi", "vec4", 1, "BRICK_BOX"),
)

#: Names the shader files use -> block expressions.
NAMES = {
    "u_eye": "bv.eye.xyz", "u_forward": "bv.forward.xyz", "u_right": "bv.right.xyz", "u_up": "bv.up.xyz",
    "u_proj": "bv.proj", "u_viewport": "bv.viewport.xy", "u_depth_scale": "bv.viewport.z",
    "u_tile": "bv.tile", "u_origin": "bv.origin.xy", "u_shift": "bv.origin.zw",
    "u_to_local": "mat3(bv.to_local[0].xyz, bv.to_local[1].xyz, bv.to_local[2].xyz)",
    "u_to_world": "mat3(bv.to_world[0].xyz, bv.to_world[1].xyz, bv.to_world[2].xyz)",
    "u_shading": "bv.shading", "u_near": "bv.misc.x", "u_unit": "bv.misc.y", "u_silhouette": "bv.misc.z",
    "u_n_parts": "int(bv.misc.w)", "u_clip_z": "bv.clip_z", "u_clip_w": "bv.clip_w",
    "u_view_range": "bv.view_range.xy", "u_depth_map": "bv.depth_map.xy",
    "u_ray_c0": "bv.ray_c0.xyz", "u_ray_depth": "bv.ray_c0.w", "u_ray_a": "bv.ray_a.xyz", "u_ray_b": "bv.ray_b.xyz",
    "u_wcolor": "bv.wcolor", "u_wregion": "bv.wregion", "u_wparam": "bv.wparam",
    "u_wramp": "bv.wramp", "u_cramp_s": "bv.cramp_s", "u_cramp_rgb": "bv.cramp_rgb",
    "u_knot_s": "bv.knot_s", "u_knot_rgba": "bv.knot_rgba",
    "u_approx": "bv.approx", "u_wapprox": "bv.wapprox",
    "u_ray_lmax": "bv.rays.x", "u_entry_slack": "bv.rays.y", "u_reentry_slack": "bv.rays.z",
    "u_exit_tie": "bv.rays.w", "u_brick_lo": "bv.brick_lo.xyz", "u_brick_hi": "bv.brick_hi.xyz",
}

#: Samplers: (name, binding, present when).
SAMPLERS = (("cell_table", 0, None), ("fb_table", 1, "NEEDS_FB_TABLE"), ("scene_depth", 2, "SCENE_DEPTH_CLIP"),
            ("clip_depths", 3, "THRESHOLD_DEPTH"))
SAMPLER_BINDING = {name: binding for name, binding, _ in SAMPLERS}

#: Flat varyings from the vertex to the fragment stage: (name, GLSL type, present when).
VARYINGS = (
    ("v_p0", "vec4", None), ("v_p1", "vec4", None), ("v_p2", "vec4", None), ("v_p3", "vec4", None),
    ("v_s", "vec4", None), ("v_g", "vec4", None), ("v_nx", "vec4", None), ("v_ny", "vec4", None),
    ("v_nz", "vec4", None), ("v_anchor", "vec3", None), ("v_mask", "int", "WIDGET_MASK"),
)
#: Fragment outputs: (name, GLSL type, present when). ``frag_depth`` (renders' Depth pass): the
#: segment's view depth times its alpha, and its alpha, blended like the colour.
#: With THRESHOLD_DEPTH (renders' Volume Depth pass) frag_color and frag_t1..3 hold the segment's
#: transmittance up to 16 trial depths (`bivar.blender.gpu_pass.GPUPass.transmittance`).
OUTPUTS = (("frag_color", "vec4", None), ("frag_depth", "vec4", "DEPTH_OUTPUT"), ("frag_t1", "vec4", "THRESHOLD_DEPTH"),
           ("frag_t2", "vec4", "THRESHOLD_DEPTH"), ("frag_t3", "vec4", "THRESHOLD_DEPTH"))
BLOCK_TYPE, BLOCK_NAME = "BivarParams", "bv"
GLSL_BLOCK = "BivarBlock"   # the uniform block's name in the plain-GLSL declarations (moderngl)


# ---------------------------------------------------------------------------
# The ray caster (`bivar.plan.rays`, addon/shaders/rays_*): an entry program (the boundary faces,
# depth-peeled into layers) and a compute program (the walk). The shader files read their data only
# through the accessors below (`cell_geo(i)`, `cell_field(i)`, `cell_mask(i)`, `entry_z(k, px)`,
# `entry_face(k, px)`, `report_add(slot, n)`). The per-cell tables are textures on both backends
# (texelFetch: on llvmpipe a micro-benchmark of a step's five texels took a third of the time of the
# same loads from a storage buffer); the entry layers and the counters are storage buffers
# on moderngl (GLSL 4.3) and textures and images on Blender's gpu module (storage buffers only from
# 5.3, no integer upload: ints travel as float bits, on both backends for the tables).

#: Per-cell records (`bivar.plan.rays.GEO_FLOATS`, `FIELD_FLOATS`): planes and ``4 * neighbour + face``
#: across each face; P0 and the five linear fields.
RAY_STRUCTS = ("struct CellGeo { vec4 plane[4]; ivec4 next; };\n"
               "struct CellField { vec4 anchor; vec4 lin[5]; };\n")
#: RGBA32F texels per cell of the geometry and field records. The per-cell textures are 2D arrays, rows
#: of CELLS_PER_ROW cells in the records' own order (`bivar.plan.rays.texture_shape`): up to
#: RAY_ROWS_ONE_LAYER rows (16.7M cells: the row limit of every GL 4.3 GPU) in one layer, whose cell i
#: sits in row i / CELLS_PER_ROW from texel (i % CELLS_PER_ROW) * texels; past that, layers of
#: RAY_CELLS_PER_LAYER cells (with RAY_LAYERED: layer i / RAY_CELLS_PER_LAYER, row (i / CELLS_PER_ROW)
#: % RAY_ROWS_PER_LAYER), 2048 layers holding 537M cells. One layer keeps the walk's fetch a 2D one.
RAY_GEO_TEXELS, RAY_FIELD_TEXELS = 5, 6
RAY_ROWS_ONE_LAYER = 16384
RAY_ROWS_PER_LAYER = 256
RAY_CELLS_PER_LAYER = CELLS_PER_ROW * RAY_ROWS_PER_LAYER
#: The per-cell textures (both backends): (name, sampler slot, texels per cell, format, programs).
#: The mask is an int as float bits (R32F). Slots stay below 8 (Blender's slots 8 and up write nothing).
RAY_CELL_TEXTURES = (
    ("geo_tex", 3, RAY_GEO_TEXELS, "RGBA32F", ("entry_fragment", "walk")),
    ("fld_tex", 4, RAY_FIELD_TEXELS, "RGBA32F", ("walk",)),
    ("mask_tex", 5, 1, "R32F", ("walk",)),     # 0: culled; else the widget mask (or 1)
)
#: Storage buffers (moderngl): (binding, member declaration, access, programs that read them).
RAY_BUFFERS = (
    (3, "float entry_z_buf[];", "readonly", ("walk",)),     # layer-major: z of each pixel's k-th entry
    (4, "int entry_face_buf[];", "readonly", ("walk",)),    # 4 * cell + face; -1: no k-th entry
    (5, "uint report_buf[];", "", ("walk",)),           # [0] rays lost, [1] cells visited, [2] overlapping
)
RAY_BUFFER_BINDING = {"entry_z": 3, "entry_face": 4, "ray_report": 5}
#: Report counters (`report_add` slots). With ``ROW_REPORT`` defined (Blender's viewport) the walk
#: also adds each image row's cell visits and integrated segments into slots RAY_REPORT_ROWS + 2 y and
#: + 2 y + 1, for the rows y < RAY_REPORT_MAX_ROWS (the viewport sizes its refinement tiles by them).
RAY_REPORT_LOST, RAY_REPORT_VISITED, RAY_REPORT_OVERLAP = 0, 1, 2
RAY_REPORT_ROWS, RAY_REPORT_MAX_ROWS = 3, 2048
RAY_REPORT_SLOTS = RAY_REPORT_ROWS + 2 * RAY_REPORT_MAX_ROWS
#: The accessors of the per-cell textures (both backends): (programs, GLSL).
RAY_ACCESSORS_CELLS = (
    (("entry_fragment", "walk"),
     "#ifdef RAY_LAYERED\n"
     "ivec3 cell_texel(int i, int texels) { return ivec3((i & (CELLS_PER_ROW_RAYS - 1)) * texels, "
     "(i >> CELLS_PER_ROW_SHIFT) & (RAY_ROWS_PER_LAYER - 1), i >> CELLS_PER_LAYER_SHIFT); }\n"
     "#else\n"
     "ivec3 cell_texel(int i, int texels) "
     "{ return ivec3((i & (CELLS_PER_ROW_RAYS - 1)) * texels, i >> CELLS_PER_ROW_SHIFT, 0); }\n"
     "#endif\n"
     "CellGeo cell_geo(int i) {\n"
     "  ivec3 at = cell_texel(i, RAY_GEO_TEXELS);\n"
     "  CellGeo c;\n"
     "  for (int k = 0; k < 4; ++k) c.plane[k] = texelFetch(geo_tex, at + ivec3(k, 0, 0), 0);\n"
     "  c.next = floatBitsToInt(texelFetch(geo_tex, at + ivec3(4, 0, 0), 0));\n"
     "  return c;\n}\n"
     "vec4 cell_plane(int i, int k) { return texelFetch(geo_tex, cell_texel(i, RAY_GEO_TEXELS) + ivec3(k, 0, 0), 0); }"),
    (("walk",),
     "CellField cell_field(int i) {\n"
     "  ivec3 at = cell_texel(i, RAY_FIELD_TEXELS);\n"
     "  CellField f;\n"
     "  f.anchor = texelFetch(fld_tex, at, 0);\n"
     "  for (int k = 0; k < 5; ++k) f.lin[k] = texelFetch(fld_tex, at + ivec3(k + 1, 0, 0), 0);\n"
     "  return f;\n}\n"
     "int cell_mask(int i) { return floatBitsToInt(texelFetch(mask_tex, cell_texel(i, 1), 0).x); }"),
)
#: The accessors of the entry layers and the counters over storage buffers (moderngl): (programs, GLSL).
RAY_ACCESSORS_BUFFERS = (
    (("walk",), "int entry_index(int k, ivec2 px) { ivec2 n = imageSize(out_color); "
                "return (k * n.y + px.y) * n.x + px.x; }\n"
                "float entry_z(int k, ivec2 px) { return entry_z_buf[entry_index(k, px)]; }\n"
                "int entry_face(int k, ivec2 px) { return entry_face_buf[entry_index(k, px)]; }\n"
                "void report_add(int slot, uint n) { atomicAdd(report_buf[slot], n); }"),
)
#: Blender's entry layers: layer k of an RG32F array texture (z, face as float bits).
RAY_ENTRY_TEXTURE = ("entries", 6, "FLOAT_2D_ARRAY", "RG32F", ("walk",))
RAY_REPORT_IMAGE = ("ray_report", 1)   # R32UI, RAY_REPORT_SLOTS x 1: the counters (Blender)
RAY_ACCESSORS_TEXTURES = (
    (("walk",),
     "float entry_z(int k, ivec2 px) { return texelFetch(entries, ivec3(px, k), 0).x; }\n"
     "int entry_face(int k, ivec2 px) { return floatBitsToInt(texelFetch(entries, ivec3(px, k), 0).y); }\n"
     "void report_add(int slot, uint n) { imageAtomicAdd(ray_report, ivec2(slot, 0), n); }"),
)
#: Plain uniforms: (name, type, programs). Blender declares them as FLOAT push constants (see
#: `ray_push_constants`): its 5.3 writes sampler units into the INT uniform at location 0.
RAY_UNIFORMS = (("u_peel", "int", ("entry_fragment",)), ("u_layers", "int", ("walk",)),
                ("u_eye_cell", "int", ("walk",)))
RAY_PREV_LAYER = ("prev_z", 7)   # sampler of the last entry layer's z (entry fragment program)
RAY_IMAGE = ("out_color", 0)     # rgba32f, the region drawn
#: Entry program: vertex attributes (name, GLSL type, moderngl format), varying, outputs (name, type).
RAY_ENTRY_ATTRIBUTES = (("in_pos", "vec3", "3f"), ("in_q", "vec3", "3f"), ("in_r", "vec3", "3f"),
                        ("in_face", "int", "1i"))
RAY_ENTRY_OUTPUTS = (("entry_out_z", "float"), ("entry_out_face", "int"))
RAY_LOCAL_SIZE = (8, 8)
#: Entry layers peeled at most per frame (both backends): each is one raster pass over the boundary
#: faces; a ray entering the mesh more often than this is not drawn (the frame is refused, by name).
RAY_MAX_LAYERS = 64


def ray_accessors(program: str, backend: str) -> str:
    """The data accessors of a ray-caster program: ``backend`` "buffers" (moderngl) or "textures" (Blender)."""
    if backend not in ("buffers", "textures"):
        raise ValueError(f"unknown ray-caster backend {backend!r}")
    table = RAY_ACCESSORS_CELLS + (RAY_ACCESSORS_BUFFERS if backend == "buffers" else RAY_ACCESSORS_TEXTURES)
    text = "\n".join(source for users, source in table if program in users)
    if program == "walk":
        text = f"#define RAY_REPORT_ROWS {RAY_REPORT_ROWS}\n#define RAY_REPORT_MAX_ROWS {RAY_REPORT_MAX_ROWS}\n" + text
    defines = {"CELLS_PER_ROW_RAYS": CELLS_PER_ROW, "CELLS_PER_ROW_SHIFT": CELLS_PER_ROW.bit_length() - 1,
               "RAY_ROWS_PER_LAYER": RAY_ROWS_PER_LAYER, "CELLS_PER_LAYER_SHIFT": RAY_CELLS_PER_LAYER.bit_length() - 1,
               "RAY_GEO_TEXELS": RAY_GEO_TEXELS, "RAY_FIELD_TEXELS": RAY_FIELD_TEXELS}
    return "".join(f"#define {name} {value}\n" for name, value in defines.items()) + text


def ray_push_constants(program: str) -> list:
    """[(name as declared, short name, expression)] of a program's plain uniforms on Blender: FLOAT push
    constants ``<name>_f`` (exact for these small ints) and the ``#define`` that reads them as ints."""
    return [(f"{name}_f", name, f"int({name}_f)") for name, _, users in RAY_UNIFORMS if program in users]


def ray_declarations(program: str, defines: dict) -> str:
    """Declarations (GLSL 4.3) in front of a ray-caster stage: ``entry_vertex``, ``entry_fragment`` or ``walk``."""
    lines = [struct_source(defines), RAY_STRUCTS,
             f"layout(std140, binding = 0) uniform {GLSL_BLOCK} {{ {BLOCK_TYPE} {BLOCK_NAME}; }};"]
    lines += [f"#define {name} {expr}" for name, expr in NAMES.items()]
    lines += [f"layout(binding = {binding}) uniform sampler2D {name};" for name, binding in samplers(defines)
              if name != "cell_table"]
    lines += [f"layout(binding = {slot}) uniform sampler2DArray {name};" for name, slot, _, _, users in RAY_CELL_TEXTURES
              if program in users]
    for binding, member, access, users in RAY_BUFFERS:
        if program in users:
            lines.append(f"layout(std430, binding = {binding}) {access} buffer RayBuffer{binding} {{ {member} }};")
    lines += [f"uniform {kind} {name};" for name, kind, users in RAY_UNIFORMS if program in users]
    if program == "entry_vertex":
        lines += [f"in {kind} {name};" for name, kind, _ in RAY_ENTRY_ATTRIBUTES]
        lines.append("flat out int v_face;")
    elif program == "entry_fragment":
        lines.append("flat in int v_face;")
        lines.append(f"layout(binding = {RAY_PREV_LAYER[1]}) uniform sampler2D {RAY_PREV_LAYER[0]};")
        lines += [f"layout(location = {slot}) out {kind} {name};" for slot, (name, kind) in enumerate(RAY_ENTRY_OUTPUTS)]
    elif program == "walk":
        lines.append(f"layout(rgba32f, binding = {RAY_IMAGE[1]}) writeonly uniform image2D {RAY_IMAGE[0]};")
        lines.append(f"layout(local_size_x = {RAY_LOCAL_SIZE[0]}, local_size_y = {RAY_LOCAL_SIZE[1]}) in;")
    else:
        raise ValueError(f"unknown ray-caster program {program!r}")
    lines.append(ray_accessors(program, "buffers"))
    return "\n".join(lines)


def _present(when, defines: dict) -> bool:
    return when is None or when in defines


def _rows(rows, defines: dict) -> int:
    return int(defines[rows]) if isinstance(rows, str) else int(rows)


def block_members(defines: dict) -> list:
    """[(member, type, rows, is_array)] of the uniform block for a program variant, in layout order."""
    return [(name, kind, _rows(rows, defines), not (rows == 1)) for name, kind, rows, when in BLOCK
            if _present(when, defines)]


def struct_source(defines: dict) -> str:
    """``struct BivarParams {...};`` for a program variant."""
    fields = [f"{kind} {name}[{rows}];" if array else f"{kind} {name};"
              for name, kind, rows, array in block_members(defines)]
    return f"struct {BLOCK_TYPE} {{\n  " + "\n  ".join(fields) + "\n};\n"


def name_defines() -> dict:
    """``{short name: block expression}``: the ``#define``\\ s that let the shader files say ``u_eye``."""
    return dict(NAMES)


def samplers(defines: dict) -> list:
    return [(name, binding) for name, binding, when in SAMPLERS if _present(when, defines)]


def outputs(defines: dict) -> list:
    """[(name, type)] of the fragment outputs, in slot order."""
    return [(name, kind) for name, kind, when in OUTPUTS if _present(when, defines)]


def varyings(defines: dict) -> list:
    return [(name, kind) for name, kind, when in VARYINGS if _present(when, defines)]


def glsl_declarations(stage: str, defines: dict) -> str:
    """The declarations a plain GLSL 3.3 backend (moderngl) puts before a stage's shader files."""
    lines = [struct_source(defines), f"layout(std140) uniform {GLSL_BLOCK} {{ {BLOCK_TYPE} {BLOCK_NAME}; }};"]
    lines += [f"#define {name} {expr}" for name, expr in NAMES.items()]
    lines += [f"uniform sampler2D {name};" for name, _ in samplers(defines)]
    direction = "out" if stage == "vertex" else "in"
    lines += [f"flat {direction} {kind} {name};" for name, kind in varyings(defines)]
    if stage == "fragment":
        lines += [f"layout(location = {slot}) out {kind} {name};" for slot, (name, kind) in enumerate(outputs(defines))]
    return "\n".join(lines)


def pack_uniforms(values: dict, defines: dict) -> np.ndarray:
    """The uniform block as float32 (rows x 4), from ``{member: array-like}`` (missing rows are 0).

    Raises
    ------
    KeyError
        A value for a member the variant does not have (a planner/shader mismatch).
    """
    members = block_members(defines)
    known = {name for name, _, _, _ in members}
    unknown = set(values) - known
    if unknown:
        raise KeyError(f"uniform block has no member(s) {sorted(unknown)} for this variant")
    out = np.zeros((sum(rows for _, _, rows, _ in members), 4), np.float64)
    row = 0
    for name, kind, rows, _ in members:
        if name in values:
            value = np.asarray(values[name], np.float64)
            if kind == "float":   # one float per vec4 row
                value = np.pad(value.reshape(-1, 1), ((0, 0), (0, 3)))
            value = value.reshape(-1)
            if value.size > 4 * rows:
                raise ValueError(f"uniform {name!r} holds {4 * rows} floats, got {value.size}")
            out[row:row + rows].reshape(-1)[:value.size] = value
        row += rows
    return out.astype(np.float32)
