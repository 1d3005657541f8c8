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
CELLS_PER_ROW = 1024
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
    ("origin", "vec4", 1, None),       # xy: pixel offset of the drawn region in the full image
    ("to_local", "vec4", 3, None),     # rows of A^-1: world directions -> cell frame
    ("to_world", "vec4", 3, None),     # rows of A: cell frame -> world directions
    ("shading", "vec4", 1, None),      # ambient, diffuse, specular, shininess
    ("misc", "vec4", 1, None),         # near, unit distance, silhouette power, approx parts
    # The pixel rays near the mesh (cell frame): ray (x, y) passes through ray_c0 + x ray_a + y ray_b,
    # on the plane through the mesh centre normal to the view axis; ray_c0.w is that plane's depth.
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
    ("knot_s", "float", "N_KNOTS", "N_KNOTS"),   # std140: a float array's stride is a vec4 row
    ("knot_rgba", "vec4", "N_KNOTS", "N_KNOTS"),
)

#: Names the shader files use -> block expressions.
NAMES = {
    "u_eye": "bv.eye.xyz", "u_forward": "bv.forward.xyz", "u_right": "bv.right.xyz", "u_up": "bv.up.xyz",
    "u_proj": "bv.proj", "u_viewport": "bv.viewport.xy", "u_depth_scale": "bv.viewport.z",
    "u_tile": "bv.tile", "u_origin": "bv.origin.xy",
    "u_to_local": "mat3(bv.to_local[0].xyz, bv.to_local[1].xyz, bv.to_local[2].xyz)",
    "u_to_world": "mat3(bv.to_world[0].xyz, bv.to_world[1].xyz, bv.to_world[2].xyz)",
    "u_shading": "bv.shading", "u_near": "bv.misc.x", "u_unit": "bv.misc.y", "u_silhouette": "bv.misc.z",
    "u_n_parts": "int(bv.misc.w)", "u_clip_z": "bv.clip_z", "u_clip_w": "bv.clip_w",
    "u_view_range": "bv.view_range.xy", "u_depth_map": "bv.depth_map.xy",
    "u_ray_c0": "bv.ray_c0.xyz", "u_ray_depth": "bv.ray_c0.w", "u_ray_a": "bv.ray_a.xyz", "u_ray_b": "bv.ray_b.xyz",
    "u_wcolor": "bv.wcolor", "u_wregion": "bv.wregion", "u_wparam": "bv.wparam",
    "u_knot_s": "bv.knot_s", "u_knot_rgba": "bv.knot_rgba",
}

#: Samplers: (name, binding, present when).
SAMPLERS = (("cell_table", 0, None), ("fb_table", 1, "NEEDS_FB_TABLE"), ("scene_depth", 2, "SCENE_DEPTH_CLIP"))
SAMPLER_BINDING = {name: binding for name, binding, _ in SAMPLERS}

#: Flat varyings from the vertex to the fragment stage: (name, GLSL type, present when).
VARYINGS = (
    ("v_p0", "vec4", None), ("v_p1", "vec4", None), ("v_p2", "vec4", None), ("v_p3", "vec4", None),
    ("v_s", "vec4", None), ("v_g", "vec4", None), ("v_nx", "vec4", None), ("v_ny", "vec4", None),
    ("v_nz", "vec4", None), ("v_anchor", "vec3", None), ("v_mask", "int", "WIDGET_MASK"),
)
#: Fragment outputs: (name, GLSL type, present when). ``frag_depth`` (renders' Depth pass): the
#: segment's view depth times its alpha, and its alpha, blended like the colour.
OUTPUTS = (("frag_color", "vec4", None), ("frag_depth", "vec4", "DEPTH_OUTPUT"))
BLOCK_TYPE, BLOCK_NAME = "BivarParams", "bv"
GLSL_BLOCK = "BivarBlock"   # the uniform block's name in the plain-GLSL declarations (moderngl)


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
