// Per-cell data of the vertex stage, read from an RGBA32F texture by
// gl_InstanceID (what both backends do: Blender's gpu module has
// draw_instanced and float textures but no per-instance vertex buffers).
// Cells are stored in draw order, CELL_TEXELS texels each (bivar/plan/cells.py:
// 3 for the positions, 4 face planes, 5 linear fields, then (mask, 0, 0, 0)),
// CELLS_PER_ROW cells per texture row. Expects sampler2D cell_table and the
// defines CELLS_PER_ROW, CELL_TEXELS (bivar/plan/interface.py).

vec4 cell_texel(int k)
{
    int row = gl_InstanceID / CELLS_PER_ROW;
    int col = (gl_InstanceID - row * CELLS_PER_ROW) * CELL_TEXELS + k;
    return texelFetch(cell_table, ivec2(col, row), 0);
}

void load_cell(out vec3 P[4], out vec4 planes[4], out vec4 lin[5])
{
    vec4 c0 = cell_texel(0), c1 = cell_texel(1), c2 = cell_texel(2);
    P[0] = c0.xyz;
    P[1] = vec3(c0.w, c1.xy);
    P[2] = vec3(c1.zw, c2.x);
    P[3] = c2.yzw;
    for (int f = 0; f < 4; ++f) planes[f] = cell_texel(3 + f);
    for (int k = 0; k < 5; ++k) lin[k] = cell_texel(7 + k);
}

int load_mask()
{
    return int(cell_texel(12).x);   // exact: masks are < 2^24
}
